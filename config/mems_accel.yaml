# mems_accel parameters: the paper's device (C5 process, Metal 3 aluminium) in vacuum.
# ros2 run mems_accel sensor_node --ros-args --params-file config/mems_accel.yaml
# Units are in the names. Per-axis overrides live under x:, y:, z: (ROS flattens them to
# x.stiffness_n_per_m, ...); their "inherit" values are 0 (or -1 for damping).
# Write exponents with a sign (7.0e+10): plain YAML 1.1 readers take 70e9 as text.
mems_accel:
  ros__parameters:
    # Material and geometry (paper eqs. 3-8, 15, 16)
    youngs_modulus_pa: 7.0e+10        # aluminium, at 300 K
    youngs_modulus_tc_per_k: -5.0e-04 # E(T) = E (1 + tc (T - 300 K)); silicon: -6.0e-05
    density_kg_per_m3: 2700.0
    layer_thickness_m: 7.7e-07        # Metal 3 of the C5 process
    beam_length_m: 1.0e-04
    beam_width_m: 3.0e-06
    beams_per_spring: 10
    proof_mass_side_m: 1.0e-04
    beam_boundary: cantilever         # cantilever (eq. 4) | guided
    spring_topology: series_of_pairs  # series_of_pairs (eq. 8) | parallel
    # Damping: 0 is vacuum (the paper's spacecraft case); air in the gaps is about 1e-6.
    damping_n_s_per_m: 0.0
    damping_model: direct             # direct | squeeze_film (b from the gas film below)
    ambient_pressure_pa: 101325.0     # squeeze_film only; 0 is vacuum
    gas_viscosity_pa_s: 1.85e-05      # air at 300 K (Sutherland in temperature_k)
    gas_mean_free_path_m: 6.8e-08     # air at 101325 Pa and 300 K (scales as T / p)
    substrate_gap_m: 2.0e-06          # under the mass: slide film of x, y (squeeze_film)
    finger_height_m: 0.0              # x, y sense-finger sidewalls (0: layer_thickness_m)
    quality_factor: 0.0               # > 0: b = sqrt(k m) / Q instead
    # Sense capacitor (the paper gives none: project defaults, see README)
    rest_gap_m: 2.0e-06
    contact_gap_m: 1.0e-08            # left on a stop: the stops are at x = +-(d0 - this)
    contact_restitution: 0.0          # rebound / impact speed (0: stays on the stop)
    contact_sticking_speed_m_per_s: 1.0e-03  # slower rebounds stick
    electrode_area_m2: 0.0            # 0: the proof-mass face a^2
    temperature_k: 300.0              # noise, gas (viscosity, mean free path) and E
    # Electrostatics, noise and electronics: all off, so the paper's closed forms hold
    sense_voltage_v: 0.0              # bias across the sense gap; pull-in above V_PI (design)
    brownian_noise: false             # true: force noise sqrt(4 kB T b) on the mass
    readout_filter: none              # none (order zero) | lowpass1 | lowpass2 | integrate_dump
    readout_cutoff_hz: 400.0          # cutoff of lowpass1 / lowpass2
    readout_noise_mps2_per_rthz: 0.0  # electronics' white noise, referred to acceleration
    readout_bias_mps2: 0.0
    # IMU error terms of the reading (docs/physics.md): all off
    turn_on_bias_sigma_mps2: 0.0      # per-run constant bias ~ N(0, sigma^2), seeded
    bias_model: flicker               # flicker | gauss_markov
    bias_instability_mps2: 0.0        # flicker: B (Allan floor 0.664 B); gauss_markov: sigma
    bias_correlation_time_s: 100.0    # gauss_markov: tau; flicker: top of the 1/f band
    bias_flicker_decades: 4           # flicker: decades of correlation time below the top
    random_walk_mps3_per_rthz: 0.0    # K (Kalibr accelerometer_random_walk)
    scale_factor_ppm: 0.0             # on the specific force before the proof masses
    misalignment_rad: [0.0, 0.0, 0.0] # die rotation about x, y, z
    cross_axis_sensitivity: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]  # row-major
    reference_temperature_k: 300.0    # the temperature coefficients are zero here
    bias_temperature_coefficient_mps2_per_k: 0.0
    scale_temperature_coefficient_ppm_per_k: 0.0
    adc_bits: 0                       # 0: ideal; else quantise over +-adc_full_scale_mps2
    adc_full_scale_mps2: 0.0          # 0: no clipping
    noise_seed: 0
    input_hold: zoh                   # zoh (steps exact) | foh (ramps exact)
    # Sense topology and readout (docs/physics.md): the paper's single plate, open loop
    sense_topology: single            # single | differential (two plates, x_op = 0)
    readout_mode: open_loop           # open_loop | force_feedback (differential only)
    loop_rate_hz: 1000000.0           # force feedback: sigma-delta loop clock
    feedback_voltage_v: 1.0           # F_fb = eps0 A V^2 / (2 d0^2); range +-F_fb / m
    loop_lead: 0.8                    # compensator x[n] - a x[n-1] + k_i sum x
    loop_integral_gain: 0.001
    cic_order: 3                      # sinc^N decimator to output_rate_hz
    loop_quantizer_levels: 2          # 2: 1-bit comparator; 3..255: multi-level feedback
    loop_quantizer_full_scale: 4.0    # multi-level: y at the top level / (F_fb h^2 / 2 m)
    x:
      stiffness_n_per_m: 0.0
      proof_mass_kg: 0.0
      damping_n_s_per_m: -1.0
      rest_gap_m: 0.0
      electrode_area_m2: 0.0
    y:
      stiffness_n_per_m: 0.0
      proof_mass_kg: 0.0
      damping_n_s_per_m: -1.0
      rest_gap_m: 0.0
      electrode_area_m2: 0.0
    z:
      stiffness_n_per_m: 0.0
      proof_mass_kg: 0.0
      damping_n_s_per_m: -1.0
      rest_gap_m: 0.0
      electrode_area_m2: 0.0
    # The node
    output_rate_hz: 1000.0
    max_wake_rate_hz: 1000.0          # lower: samples leave in blocks, less CPU per sample
    frame_id: imu_link                # the sensor frame (outputs; force_cmd)
    input_frame_id: ''                # frame accel_cmd / imu_truth must carry ('': any)
    max_command_latency_s: 0.005
    output_delay_s: 0.0               # > 0: samples wait this long for late commands
    output_mode: grid                 # on_input: one sample per input stamp (a simulator's)
    mount_rpy_rad: [0.0, 0.0, 0.0]    # roll, pitch, yaw of the sensor in the input frame
    autostart: true                   # false: wait unconfigured for lifecycle transitions
