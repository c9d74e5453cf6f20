#!/usr/bin/env bash
# Mutation checks (docs/MUTATIONS.md): builds a deliberately broken product
# in a tree of its own and runs the tests that must catch that defect. A
# mutation is a patch, scripts/mutations/NAME.patch, applied to a scratch
# copy of the source tree (build-mut-NAME/src: the files git tracks, as they
# are in the working tree; built in build-mut-NAME/src/build); the product's code holds no hook for it. Prints
# CAUGHT (the test failed) or NOT CAUGHT (it passed) per test. Exit status 0
# only if every listed test failed on every mutated build asked for; 1 if
# one was not caught (or could not be run, or its patch no longer applies);
# 2 on a usage error.
#
#   scripts/mutation-checks.sh [NAME... | all]      (default: all)
#   scripts/mutation-checks.sh --check-patches      every patch applies to the tree (fast; a CTest test)
#   GAZE_MUT_JOBS=1 (build jobs; 1 while others build on this machine)
#
# The tests run as they do in CI: on the loopback Cyclone configuration (or
# the network namespaces they build themselves), each bounded in time.
set -uo pipefail
cd "$(dirname "$0")/.."
src=$(pwd)
jobs=${GAZE_MUT_JOBS:-1}
patches=$src/scripts/mutations

# mutation -> ctest regex of the tests that must catch it.
declare -A MUST_CATCH=(
  # The controller publishes only every 3rd tick (services/gaze_controller/main.cpp).
  [SKIP_TICKS]='^security\.SecureProfile\.SystemTracksAsThePlainOneDoes$|^System\.PaperTrajectoryEndToEndMatchesTheInProcessSimulator$'
  # Servo gateway (common/src/servo_core.cpp): staleness detected 100 ms late.
  [LATE_STALE]='^ServoCore\.FollowsTheOwnerThenStopsInARampExactlyAtTheCommandTimeout$|^Faults\.ControllerKilledOrStalledStopsTheHeadInARamp$|^RobotNetwork\.ServoComputerPartitionStopsTheHeadThenRecovers$'
  # Hands over to a standby only after its stop timeout (a stop and a restart, as under DDS exclusive ownership).
  [NO_HANDOVER]='^ServoCore\.HotStandbyTakesOverBeforeTheStopAndThePrimaryTakesBack$|^Faults\.HotStandbyTakesOverWhenThePrimaryDies$'
  # Holds the last velocity after the commands stop.
  [HOLD_VELOCITY]='^ServoCore\.NoAliveWriterOrNoStateStopsAndAStalledLoopResumesFromTheMeasuredVelocity$|^Faults\.ControllerKilledOrStalledStopsTheHeadInARamp$'
  # Judges command ages on the controller's realtime stamp (the servo gateway before issue 10).
  [REALTIME_AGES]='^ServoCore\.ThisComputersClockStepsChangeNothing$|^Faults\.ClockStepsOfTheServoAndControllerComputersNeverHoldAVelocity$'
  # The two-eye head's right pan is held where it is: no vergence (common/src/gaze_controller.cpp, GazeController::command).
  [RIGHT_PAN_HELD]='^VergenceSim\.PaperTrajectoryBothEyesOnTheTarget$|^VergenceSim\.DepthApproachTo05m$|^VergenceSim\.DepthApproachTo03m$|^VergenceSim\.RightPanFollowsTheDepth$|^VergenceSim\.BothEyesSettleOnANearTargetAndOnALookAtPoint$|^Launcher\.SevenJointHeadKeepsBothEyesOnTheTargetAcrossTheServices$'
  # The relative velocity of the egomotion feedforward with its sign flipped (common/src/egomotion_state.cpp).
  # The stereo front end poses the cameras at the newest joint state instead of the exposure midpoint's
  # (services/vision_gateway/stereo_pipeline.cpp): the cameras' motion since the exposure lands in the point.
  # The application SDK's waits take every queued event (common/dds/src/client.cpp; the client before issue 23).
  [WAITS_SWALLOW_EVENTS]='^ClientSdk\.EveryEventReachesNextEventAfterTheWaits$'
  # The application SDK writes its log lines to stdout without a log callback (common/dds/src/client.cpp, log_none.cpp).
  [CLIENT_LOGS_TO_STDOUT]='^ClientSdk\.StartFailuresAreReportedNotThrownAndNothingIsLogged$'
  [POSE_AT_NEWEST]='^StereoPipelineTest\.AFrameWhoseExposureTheJointStateDoesNotCoverIsRefused$|^StereoSystem\.TheRenderedLoopTracksThePaperTrajectory$'
  # The wide-angle pair is never used (services/vision_gateway/stereo_pipeline.cpp): a target outside the narrow field is never seen.
  [WIDE_IGNORED]='^StereoPipelineTest\.TheWidePairAcquiresWhatTheNarrowPairCannotSee$|^WidePairAcquisition\.AcquiresABallOutsideTheNarrowFieldAndHandsItOver$'
  # Secure by default (common/dds/src/net_security.cpp, dds.cpp; deploy/security/make-pki.sh; docs/SECURITY.md):
  # a plain configuration on a network interface accepted without the opt-in;
  [PLAIN_ACCEPTED]='^security\.SecureByDefault\.PlainConfigurationOnANetworkInterfaceIsRefusedUnlessAllowed$|^security\.SecureByDefault\.ServiceOnThePlainRobotProfileExitsWithTheReasonAndTheOptIn$'
  # an expired identity certificate not caught at start-up (Cyclone's own generic participant failure instead);
  [EXPIRED_ACCEPTED]='^security\.Pki\.ExpiredOrNotYetValidCertificateIsRefusedAtStartWithTheDatesAndHowToRenew$'
  # the health state without the notice (PLAIN NETWORK, CERT EXPIRES in N days);
  [NO_HEALTH_NOTICE]='^security\.Pki\.CertificateNearItsEndIsReportedInTheLogAndTheHealthState$|^security\.SecureByDefault\.PlainConfigurationOnANetworkInterfaceIsRefusedUnlessAllowed$'
  # make-pki.sh add grants the new identity the intruder's permissions instead of its role's.
  [ADD_WRONG_ROLE]='^security\.Pki\.NewApplicationIdentityAddedToTheRunningSystemSteersTheHeadWithoutARestart$'
  [EGOMOTION_SIGN]='^EgomotionClosedLoop\.StaticTargetTorsoYawFiveTimesLowerRms$|^EgomotionClosedLoop\.StaticTargetWalkFiveTimesLowerRms$|^EgomotionClosedLoop\.PaperTrajectoryWithBaseMotionOnBeatsOff$'
)
# mutation -> the test executables to build (their services come as dependencies).
declare -A TARGETS=(
  [SKIP_TICKS]='security_test system_test'
  [LATE_STALE]='servo_core_test fault_test netns_test'
  [NO_HANDOVER]='servo_core_test fault_test'
  [HOLD_VELOCITY]='servo_core_test fault_test'
  [REALTIME_AGES]='servo_core_test fault_test'
  [RIGHT_PAN_HELD]='vergence_sim_test launcher_test'
  [EGOMOTION_SIGN]='egomotion_test'
  [POSE_AT_NEWEST]='stereo_pipeline_test stereo_system_test'
  [WIDE_IGNORED]='stereo_pipeline_test stereo_system_test'
  [WAITS_SWALLOW_EVENTS]='client_sdk_test'
  [CLIENT_LOGS_TO_STDOUT]='client_sdk_test'
  [PLAIN_ACCEPTED]='security_test'
  [EXPIRED_ACCEPTED]='security_test'
  [NO_HEALTH_NOTICE]='security_test'
  [ADD_WRONG_ROLE]='security_test'
)
ORDER=(SKIP_TICKS LATE_STALE NO_HANDOVER HOLD_VELOCITY REALTIME_AGES RIGHT_PAN_HELD EGOMOTION_SIGN POSE_AT_NEWEST
       WAITS_SWALLOW_EVENTS CLIENT_LOGS_TO_STDOUT WIDE_IGNORED PLAIN_ACCEPTED EXPIRED_ACCEPTED NO_HEALTH_NOTICE
       ADD_WRONG_ROLE)

usage() { echo "usage: $0 [${ORDER[*]} | all | --check-patches]" >&2; exit 2; }

# A scratch copy of the tree with the mutation's patch applied (the web
# view's npm packages, not tracked, are linked in).
make_scratch() {
  local name=$1 dir=$2
  rm -rf "$dir" && mkdir -p "$dir" || return 1
  (cd "$src" && git ls-files -z --cached --others --exclude-standard | xargs -0 -r ls -d 2>/dev/null |
    tar -cf - --no-recursion -T -) | tar -xf - -C "$dir" || return 1
  [[ -d $src/services/gaze_monitor/web/node_modules ]] &&
    ln -sfn "$src/services/gaze_monitor/web/node_modules" "$dir/services/gaze_monitor/web/node_modules"
  patch -d "$dir" -p1 --forward --quiet <"$patches/$name.patch"
}

if [[ ${1:-} == --check-patches ]]; then
  bad=0
  for n in "${ORDER[@]}"; do
    if [[ ! -f $patches/$n.patch ]]; then
      echo "mutation-checks: $n: no $patches/$n.patch"; bad=1
    elif ! out=$(patch -d "$src" -p1 --dry-run --forward <"$patches/$n.patch" 2>&1); then
      echo "mutation-checks: $n: the patch no longer applies to the tree (refresh it: docs/MUTATIONS.md):"
      printf '%s\n' "$out" | sed 's/^/    /'; bad=1
    else
      echo "mutation-checks: $n: applies"
    fi
  done
  exit "$bad"
fi

names=()
if [[ $# -eq 0 || $* == all ]]; then
  names=("${ORDER[@]}")
else
  for n in "$@"; do
    [[ -n ${MUST_CATCH[$n]:-} ]] || { echo "mutation-checks: unknown mutation '$n'" >&2; usage; }
    names+=("$n")
  done
fi

all_caught=1
summary=()
for name in "${names[@]}"; do
  scratch=$src/build-mut-$name/src
  # The build tree inside the copy, as build/ is in the tree: the same
  # relative paths, so that a compiler cache (ccache) reuses what it can.
  tree=$scratch/build
  echo "== $name: scripts/mutations/$name.patch on a copy of the tree ($scratch); build ${TARGETS[$name]} in $tree (-j$jobs)"
  mkdir -p "$src/build-mut-$name"
  if ! make_scratch "$name" "$scratch" >"$src/build-mut-$name/patch.log" 2>&1; then
    echo "mutation-checks: $name: the patch does not apply ($src/build-mut-$name/patch.log)" >&2
    summary+=("$name: PATCH FAILED"); all_caught=0; continue
  fi
  mkdir -p "$tree"
  generator=()
  command -v ninja >/dev/null && [[ ! -f $tree/CMakeCache.txt ]] && generator=(-G Ninja)
  if ! cmake -S "$scratch" -B "$tree" "${generator[@]}" -DGAZE_BUILD_TESTS=ON >"$tree/configure.log" 2>&1; then
    echo "mutation-checks: $name: configure failed ($tree/configure.log)" >&2
    summary+=("$name: BUILD FAILED"); all_caught=0; continue
  fi
  # shellcheck disable=SC2086
  if ! cmake --build "$tree" -j"$jobs" --target ${TARGETS[$name]} >"$tree/build.log" 2>&1; then
    echo "mutation-checks: $name: build failed ($tree/build.log)" >&2
    tail -n 20 "$tree/build.log" >&2
    summary+=("$name: BUILD FAILED"); all_caught=0; continue
  fi
  # (ctest -N also lists the fixtures the matches need: keep the matches only.)
  mapfile -t tests < <(ctest --test-dir "$tree" -N -R "${MUST_CATCH[$name]}" | sed -n 's/^ *Test *#[0-9]*: \(.*\)$/\1/p' |
    grep -E "${MUST_CATCH[$name]}")
  if [[ ${#tests[@]} -eq 0 ]]; then
    echo "mutation-checks: $name: no test matches '${MUST_CATCH[$name]}'" >&2
    summary+=("$name: NO TEST"); all_caught=0; continue
  fi
  for t in "${tests[@]}"; do
    re="^$(printf '%s' "$t" | sed 's/[].[^$*+?(){}|\\]/\\&/g')\$"
    log=$tree/mutation-$t.log
    echo "-- $name: $t"
    ctest --test-dir "$tree" -R "$re" --output-on-failure --timeout 900 >"$log" 2>&1
    line=$(grep -E "Test +#[0-9]+: $(printf '%s' "$t" | sed 's/[].[^$*+?(){}|\\]/\\&/g') " "$log" | tail -n 1)
    if [[ $line == *Passed* ]]; then
      verdict="NOT CAUGHT"; all_caught=0
    elif [[ $line == *Failed* || $line == *Timeout* || $line == *Exception* ]]; then
      verdict="CAUGHT"
    else
      verdict="NOT RUN (see $log)"; all_caught=0
    fi
    echo "$name $t: $verdict"
    if [[ $verdict == CAUGHT ]]; then
      # The failure lines: what the test saw.
      grep -E "Failure|Expected|Which is|expected|Value of|Actual|INCONCLUSIVE" "$log" | head -n 12 | sed 's/^/    /'
    fi
    summary+=("$name $t: $verdict")
  done
done
echo "== mutation checks"
printf '%s\n' "${summary[@]}"
if [[ $all_caught -eq 1 ]]; then
  echo "every listed test caught its mutation"
  exit 0
fi
echo "NOT every listed test caught its mutation"
exit 1
