# Parameters of radar_diffusion_node (radar_diffusion_ros). Every parameter has a descriptor:
#   ros2 param describe /radar_diffusion_node <name>
# Read-only (start-up) parameters cannot change at run time; the dynamic ones (threshold,
# num_steps, num_samples, max_range_m, history_frames, publish_cfar, publish_images) can:
#   ros2 param set /radar_diffusion_node threshold 0.4
/**:
  ros__parameters:
    # Topics
    input_topic: /dca_node/data_cube          # dca1000_device/RadarCubeMsg (ColoRadar, ARPG driver, dca1000_bridge)
    output_topic: /radar/dense_points         # sensor_msgs/PointCloud2 x, y, z, intensity (= model confidence)
    cfar_topic: /radar/cfar_points
    rah_image_topic: /radar/rah_image
    bev_image_topic: /radar/bev_image
    frame_id: ""                              # empty: the input frame's frame id

    # Input QoS. A 786 KB RadarCubeMsg sent best-effort is lost entirely with the default Fast DDS
    # settings (it does not fit the shared-memory segment and falls back to fragmented UDP), so the
    # default is reliable keep-last 2, which delivers every frame from reliable publishers
    # (dca1000_bridge, bag_replay, rosbag2) and, with DDS's compatibility rules, cannot match a
    # best-effort publisher: see README "QoS" before changing it.
    qos_reliability: reliable
    qos_depth: 2
    qos_durability: volatile

    # Model (empty: the packaged default consistency model)
    model_path: ""
    execution_providers: [CPUExecutionProvider]   # e.g. [TensorrtExecutionProvider, CUDAExecutionProvider, CPUExecutionProvider]
    threads: 1                                # onnxruntime intra-op threads: 1 leaves a core of a 2-core computer to
                                              # DDS and the RAH (benchmark-node: lower and steadier p95 than 2)
    spin_wait: false                          # true: onnxruntime threads spin between operators (only with idle cores)
    seed: 0

    # Radar configuration (empty: packaged ColoRadar AWR1843 files)
    waveform_cfg: ""
    antenna_cfg: ""
    coupling_calib: ""                        # "none" disables coupling removal

    # Run-time tunables
    # threshold: BEV probability for a point; not set here, so the model's own (tuned on its training
    # split, in its metadata; the paper's 64/255 = 0.251 when untuned) applies. Set it to override.
    num_steps: 1                              # 1 = one-step consistency sampling
    num_samples: 1                            # >1: K noise seeds in one batch, intensity = agreement
    max_range_m: 16.0
    history_frames: 1                         # average predictions over the last N frames
    publish_cfar: false
    publish_images: false

    # Diagnostics
    diagnostics_rate_hz: 1.0
    stale_timeout_s: 3.0
