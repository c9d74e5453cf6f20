# Prometheus alert rules over gaze_monitor's metrics (docs/RECORDING.md,
# "Prometheus metrics"). Load with `rule_files: [gaze-alerts.yml]` in
# prometheus.yml, scraping gaze_monitor's exporter (monitor.prometheus_address,
# default 127.0.0.1:9464). Every metric used here is checked against a running
# gaze_monitor by the test gaze_monitor.GazeMonitor.ExportsPrometheusMetricsAndPrintsTheLiveStatus.
# Thresholds: a nominal run has no deadline miss and no liveliness loss
# (docs/DEPLOY.md); the pointing error is about 2 deg rms on the paper's
# trajectory, 0.25 deg at rest (docs/PAPER_RESULTS.md). The pointing error is
# judged against the goal in force (docs/MONITORING.md): none of these fires on
# a correct goal run (track target 1, look at a point, relax), tested by
# GoalMonitoring.ShippedAlertsStayQuietOnACorrectGoalRun.
groups:
  - name: gaze
    rules:
      - alert: GazeDeadlineMissesRising
        expr: sum by (service, topic) (increase(gaze_deadline_missed_total[1m])) > 3
        for: 1m
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.service }} misses DDS deadlines on {{ $labels.topic }}"
          description: "{{ $value | printf \"%.0f\" }} deadline misses in the last minute (none in a nominal run): a late or stalled writer, or a loaded machine."
      - alert: GazeLivelinessLost
        expr: sum by (service, topic) (increase(gaze_liveliness_lost_total[2m])) > 0
        labels:
          severity: critical
        annotations:
          summary: "{{ $labels.service }} lost the liveliness of a writer of {{ $labels.topic }}"
          description: "A writer (controller, servo gateway) died or stalled for longer than its lease (dds.liveliness_lease_s)."
      - alert: GazeControllerNotTracking
        # TRACKING (the vision target), FIXATING (an application goal) or RELAXED (an application's
        # RELAX: the head was told to stay) is at work; any other state (WAITING_FOR_TARGET, COASTING,
        # TARGET_LOST, NO_JOINT_STATE) for 10 s is not.
        expr: max by (controller_id) (gaze_controller_status{state=~"TRACKING|FIXATING|RELAXED"}) == 0
        for: 10s
        labels:
          severity: warning
        annotations:
          summary: "gaze controller {{ $labels.controller_id }} is not tracking"
          description: "Its status has been neither TRACKING, FIXATING nor RELAXED for more than 10 s (see gaze_controller_status)."
      - alert: GazeRejectedInputsRising
        expr: sum by (service, topic) (increase(gaze_rejected_samples_total[5m])) > 10
        for: 1m
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.service }} rejects input on {{ $labels.topic }}"
          description: "{{ $value | printf \"%.0f\" }} samples refused by validation in 5 min: a misconfigured sender (units, frame, clock) or a faulty one."
      - alert: GazePointingErrorHigh
        # Against the goal in force: its target's truth (needs gaze/target_truth, simulated camera),
        # its point or angles, else the controller's goal error; NaN (no alert) under RELAX and for
        # a tracked target without truth. Target 0's error whatever the goal:
        # gaze_target0_pointing_error_degrees (not alerted on).
        expr: gaze_pointing_error_degrees > 5
        for: 10s
        labels:
          severity: warning
        annotations:
          summary: "pointing error above 5 deg for 10 s"
          description: "The gaze is {{ $value | printf \"%.1f\" }} deg off the goal in force (see gaze_goal_mode, gaze_goal_state)."
      - alert: GazeGoalNotReached
        # A static goal (point, pixel, angles, hold, home) still MOVING after 10 s: the gaze does not
        # get there (a correct one is reached within 3 s, docs/GOALS.md).
        expr: max(gaze_goal_state{state="MOVING"}) == 1
        for: 10s
        labels:
          severity: warning
        annotations:
          summary: "the goal in force has not been reached for 10 s"
          description: "gaze_goal_state has been MOVING for more than 10 s (see gaze_goal_mode, gaze_goal_seq, gaze_goal_error_degrees)."
      - alert: GazeNoControllerAlive
        expr: gaze_alive_controllers == 0
        for: 5s
        labels:
          severity: critical
        annotations:
          summary: "no gaze controller publishes its status"
          description: "gaze_monitor has seen no controller status for more than 5 s."
      - alert: GazeRecordingDiskLow
        # Free space under the recording below monitor.recording_low_free_mb (default 64 MB, about
        # 8 min of recording): it is still recording; at 4 MB free, or a failed write, it pauses.
        expr: gaze_recording_disk_low == 1
        for: 10s
        labels:
          severity: warning
        annotations:
          summary: "the disk under the recording is nearly full"
          description: "the free space under gaze_monitor's recording is below monitor.recording_low_free_mb (gaze_recording_free_bytes shows what is left): make room, or lower monitor.recording_max_mb, before the recording pauses."
      - alert: GazeRecordingPaused
        # A write of the recording failed (a full disk): gaze_monitor goes on (metrics, web view)
        # but drops what it would record until there is room again (docs/RECORDING.md "A full disk").
        expr: gaze_recording_paused == 1
        for: 30s
        labels:
          severity: warning
        annotations:
          summary: "the recording is paused: its disk is full"
          description: "gaze_monitor has recorded nothing for 30 s (gaze_recording_samples_dropped counts what it dropped); free space under its folder (monitor.recording_max_mb bounds a recording)."
