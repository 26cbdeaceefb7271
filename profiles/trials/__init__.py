"""From impact trials to airframe profiles: the paper's impact-campaign toolchain.

Trial format (``fleetsafe-trials/1``; manifests written as ``fleetsafe-bench/1``, its first
name, still load)
==========================================================================================
A campaign is a directory with a manifest (TOML) and two CSV files per trial. All CSVs have a
header line and comma-separated numbers; paths in the manifest are relative to it.

Force CSV (the acquisition system, 6250 Hz in the paper)::

    time_s,force_1_n,force_2_n,force_3_n,accel_mps2,trigger_v
    10.2310000,0.4127,-0.2210,0.1033,0.12,0.004

- ``time_s`` (name: ``sensors.time_column``), strictly increasing, at ``sensors.force_rate_hz``;
- one column per load cell (``sensors.force_columns``); they are summed, so each is the force
  one cell carries, in ``units.force``; piezo zero offsets are removed by the pipeline;
- optional accelerometer column (``sensors.accel_column``), in ``units.acceleration``;
- optional trigger column (``sensors.trigger_column``, default ``trigger_v``): the recorded
  5 V TTL pulse sent just before launch.

Distance CSV (the rangefinder, 1000 Hz in the paper)::

    time_s,distance_m
    1234.5670000,0.951

- distance from the wall to the drone along the rail (decreasing on approach), in
  ``units.distance``; dropouts may be written as 0 or left non-finite (they are outliers);
- optionally its own trigger column.

Trigger times. Each stream's trigger is ``trigger_force_s``/``trigger_range_s`` of the
trial's manifest entry (on that stream's own clock), or else the first rising edge through
2.5 V of its trigger column. Both streams are then on "seconds since the trigger".

Manifest::

    format = "fleetsafe-trials/1"
    date = "2025-06-03"            # campaign date (ISO)
    tilt_deg = 0.0                 # default orientation of the trials

    [airframe]                     # becomes the profile's header
    id = "cognifly-carbon"         # [a-z0-9_-], the profile id
    name = "Cognifly (carbon rods, TPU joints)"
    mass_kg = 0.27
    max_speed_mps = 8.0            # the profile's platform limits
    max_decel_mps2 = 15.0
    radius_m = 0.0                 # optional

    [sensors]                      # all optional; paper defaults shown
    force_rate_hz = 6250.0
    range_rate_hz = 1000.0
    time_column = "time_s"
    force_columns = ["force_1_n", "force_2_n", "force_3_n"]
    accel_column = "accel_mps2"    # optional
    distance_column = "distance_m"
    trigger_column = "trigger_v"
    load_cell_full_scale_n = 500.0 # optional: samples at full scale are clipped

    [units]                        # optional: s|ms, N|kN, m|cm|mm, m/s^2|g
    time = "s"
    force = "N"
    distance = "m"
    acceleration = "m/s^2"

    [pipeline]                     # optional: any `PipelineParams` threshold, e.g.
    force_onset_n = 6.0

    [[trials]]
    id = "carbon-0-01"
    tilt_deg = 0.0                 # optional, overrides the top-level tilt_deg
    force_csv = "trials/carbon-0-01_force.csv"
    range_csv = "trials/carbon-0-01_range.csv"
    trigger_range_s = 1234.5      # optional (see Trigger times)

Each tilt becomes one impact model of the profile. Every manifest error names the file, the
field (``trials[2].tilt_deg``) and the allowed range; every trial error names the trial.

Modules, one concept each: `manifest` (format), `trial_data` (reading, Stage 1 checks),
`align` (trigger), `velocity` (median + Kalman), `force` (sum, offset, Butterworth),
`impact` (contact window, impulse), `pipeline` (one trial, a campaign), `fits`, `build`
(profile), `tables` and `report` (plots, drawn by `profiles.chart`), `pulse` and `synth`
(synthetic campaigns), `paper_rows` (the paper's table), `cli`, `benchmark`.
"""
