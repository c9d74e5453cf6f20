<?xml version="1.0" encoding="UTF-8"?>
<!-- Cyclone DDS 0.10 configuration for the robot network, SECURE (the
     default: deploy/gaze.env and the systemd units point at it): DDS Security
     (authentication, access control, encrypted control topics;
     docs/SECURITY.md) on the settings of cyclonedds-robot-plain.xml (one
     interface, unicast discovery to the robot's computers, no multicast;
     GAZE_NET_IFACE, GAZE_PEER_VISION, GAZE_PEER_CONTROL, GAZE_PEER_SERVO from
     /etc/gaze/gaze.env) plus the Security section of cyclonedds-secure-loopback.xml:
       GAZE_SECURITY_DIR  the computer's part of the PKI (default /etc/gaze/security)
       GAZE_IDENTITY      the service's identity (set in each systemd unit)
     Every computer of one robot must use the same profile: a secure
     participant and a plain one never talk to each other. -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain id="any">
    <General>
      <Interfaces>
        <NetworkInterface name="${GAZE_NET_IFACE}"/>
      </Interfaces>
      <AllowMulticast>false</AllowMulticast>
      <MaxMessageSize>1400B</MaxMessageSize>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>20</MaxAutoParticipantIndex>
      <Peers>
        <Peer address="${GAZE_PEER_VISION}"/>
        <Peer address="${GAZE_PEER_CONTROL}"/>
        <Peer address="${GAZE_PEER_SERVO}"/>
      </Peers>
    </Discovery>
    <Internal>
      <!-- small control samples: send at once, no batching delay -->
      <LateAckMode>false</LateAckMode>
    </Internal>
    <Security>
      <Authentication>
        <Library path="/usr/lib/x86_64-linux-gnu/libddsc0debian/libdds_security_auth.so"
                 initFunction="init_authentication" finalizeFunction="finalize_authentication"/>
        <IdentityCA>file:${GAZE_SECURITY_DIR:-/etc/gaze/security}/identity_ca.pem</IdentityCA>
        <IdentityCertificate>file:${GAZE_SECURITY_DIR:-/etc/gaze/security}/${GAZE_IDENTITY:-GAZE_IDENTITY_not_set}/cert.pem</IdentityCertificate>
        <PrivateKey>file:${GAZE_SECURITY_DIR:-/etc/gaze/security}/${GAZE_IDENTITY:-GAZE_IDENTITY_not_set}/key.pem</PrivateKey>
      </Authentication>
      <AccessControl>
        <Library path="/usr/lib/x86_64-linux-gnu/libddsc0debian/libdds_security_ac.so"
                 initFunction="init_access_control" finalizeFunction="finalize_access_control"/>
        <PermissionsCA>file:${GAZE_SECURITY_DIR:-/etc/gaze/security}/permissions_ca.pem</PermissionsCA>
        <Governance>file:${GAZE_SECURITY_DIR:-/etc/gaze/security}/governance.p7s</Governance>
        <Permissions>file:${GAZE_SECURITY_DIR:-/etc/gaze/security}/${GAZE_IDENTITY:-GAZE_IDENTITY_not_set}/permissions.p7s</Permissions>
      </AccessControl>
      <Cryptographic>
        <Library path="/usr/lib/x86_64-linux-gnu/libddsc0debian/libdds_security_crypto.so"
                 initFunction="init_crypto" finalizeFunction="finalize_crypto"/>
      </Cryptographic>
    </Security>
    <Tracing>
      <Verbosity>warning</Verbosity>
      <OutputFile>stderr</OutputFile>
    </Tracing>
  </Domain>
</CycloneDDS>
