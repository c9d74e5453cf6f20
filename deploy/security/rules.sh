# The security rules of the gaze controller, in one place (sourced by
# make-pki.sh): who may publish and subscribe which topic (the permissions
# documents), and how each topic is protected (the governance document).
# docs/SECURITY.md has them as a table; change both together.

# Roles: one per service, plus the bench and the test intruder.
GAZE_ROLES="vision_gateway gaze_controller servo_gateway gaze_monitor application bench intruder"
role_known() { case " $GAZE_ROLES " in *" $1 "*) return 0 ;; *) return 1 ;; esac; }

# Topics a role may publish / subscribe (space-separated; DDS Security
# fnmatch patterns). Everything not listed is denied (<default>DENY</default>).
role_publish() {
  case "$1" in
    vision_gateway) echo "gaze/target_observation gaze/target_truth gaze/health" ;;
    gaze_controller) echo "gaze/joint_command gaze/controller_status gaze/health gaze/gaze_event" ;;
    servo_gateway) echo "gaze/joint_state gaze/servo_apply gaze/health gaze/base_motion" ;;  # base_motion: the simulated head's moving base
    gaze_monitor) echo "" ;;  # reads only
    application) echo "gaze/gaze_goal" ;;  # gaze::Client, gazectl: may steer the gaze (docs/GOALS.md)
    bench) echo "bench/ping bench/pong" ;;
    intruder) echo "test/harmless" ;;
  esac
}
role_subscribe() {
  case "$1" in
    vision_gateway) echo "" ;;
    gaze_controller) echo "gaze/target_observation gaze/joint_state gaze/gaze_goal gaze/servo_apply gaze/base_motion" ;;  # servo_apply: its commands' wait for the servo tick (phase steering)
    servo_gateway) echo "gaze/joint_command gaze/target_truth" ;;  # target_truth: the simulated base's time origin (the camera's epoch)
    gaze_monitor) echo "gaze/*" ;;
    application) echo "gaze/gaze_event gaze/controller_status" ;;
    bench) echo "bench/ping bench/pong" ;;
    intruder) echo "test/harmless" ;;
  esac
}

# Every DDS domain: the robot chooses its own (GAZE_DDS_DOMAIN), tests use theirs.
domains_xml() { echo "<domains><id_range><min>0</min><max>230</max></id_range></domains>"; }

# topic_rule EXPRESSION METADATA_KIND DATA_KIND
topic_rule() {
  cat <<XML
      <topic_rule>
        <topic_expression>$1</topic_expression>
        <enable_discovery_protection>true</enable_discovery_protection>
        <enable_liveliness_protection>true</enable_liveliness_protection>
        <enable_read_access_control>true</enable_read_access_control>
        <enable_write_access_control>true</enable_write_access_control>
        <metadata_protection_kind>$2</metadata_protection_kind>
        <data_protection_kind>$3</data_protection_kind>
      </topic_rule>
XML
}

# The governance document. Topic rules: the first matching expression wins.
#  - control topics (what moves the head, and what it is computed from):
#    every submessage encrypted and authenticated per receiver (a reader
#    that holds the writer's key, e.g. the monitor, cannot forge a command
#    for the servo gateway); the payload needs no second encryption;
#  - bench/*: protected exactly as the control topics (the cost measured is theirs);
#  - everything else (records, health, test/harmless): signed submessages.
write_governance() {
  cat <<XML
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      $(domains_xml)
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>NONE</rtps_protection_kind>
      <topic_access_rules>
$(for t in gaze/joint_command gaze/joint_state gaze/target_observation gaze/base_motion "bench/*"; do
    topic_rule "$t" ENCRYPT_WITH_ORIGIN_AUTHENTICATION NONE
  done)
$(topic_rule "*" SIGN NONE)
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
XML
}

# topics_xml TOPIC... -> <topics><topic>..</topic>...</topics>
topics_xml() {
  printf '<topics>'
  local t
  for t in "$@"; do printf '<topic>%s</topic>' "$t"; done
  printf '</topics>'
}

# write_permissions NAME SUBJECT ROLE NOT_BEFORE NOT_AFTER
write_permissions() {
  local name=$1 subject=$2 role=$3 nb=$4 na=$5 pub sub
  pub=$(role_publish "$role")
  sub=$(role_subscribe "$role")
  cat <<XML
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="$name">
      <subject_name>$subject</subject_name>
      <validity>
        <not_before>$nb</not_before>
        <not_after>$na</not_after>
      </validity>
      <allow_rule>
        $(domains_xml)
XML
  # shellcheck disable=SC2086  # word splitting of the topic lists is intended
  {
    # Every endpoint is in its robot's partition gaze.<robot_id> (docs/DEPLOY.md):
    # an identity is granted its own robot's partition only (GAZE_ROBOT_ID when
    # the PKI is made, default head0), no wildcard.
    local part="gaze.${GAZE_ROBOT_ID:-head0}"
    [ -n "$pub" ] && echo "        <publish>$(topics_xml $pub)<partitions><partition>$part</partition></partitions></publish>"
    [ -n "$sub" ] && echo "        <subscribe>$(topics_xml $sub)<partitions><partition>$part</partition></partitions></subscribe>"
  }
  cat <<XML
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
XML
}
