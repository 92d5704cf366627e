# CarveNodelet parameters (private namespace). README.md documents every key.
# Frames (REP 103 / 105)
map_frame: map
camera_frame: ""            # empty: the image's header.frame_id
odom_frame: ""              # set odom_frame and base_frame to publish map->odom instead of map->camera
base_frame: ""
publish_tf: true
map_alignment: auto         # auto | gravity (z up at the first camera) | odom | camera (first optical frame)
# Engine
engine: network             # network | groundtruth
weights: ""                 # model.safetensors (VGGT-1B or CARVE)
config: ""                  # config.json; empty = VGGT-1B
key_mapping: ""
device: cpu                 # cpu | cuda
dtype: fp32                 # fp32 | bf16 | fp16 (cuda only)
threads: 0                  # 0: leave the process-wide thread settings alone
tune_allocator: false
gt_world_frame: world       # groundtruth engine: ground-truth TF (world -> camera)
gt_camera_frame: camera_gt
corrupt: ""
# Inputs (README "Running on your camera")
transport: raw              # raw | compressed (image/compressed, JPEG/PNG decoded in the nodelet)
depth_transport: raw        # raw | compressedDepth
intrinsics: estimated       # estimated (network FoV) | calibrated (camera_info) | auto
calibrated_depth: keep_depth  # keep_depth | focal_ratio: how predictions follow the calibration
rectified: false            # images rectified by image_proc (launch rectify:=true): camera_info's P
camera_info_sync_tolerance_s: 0.02
use_imu: false              # map up from the accelerometer on `imu` (launch imu:=TOPIC)
# Scheduling
queue_size: 4
image_timeout_s: 5.0
tf_timeout_s: 0.5
time_jump_back_s: 1.0
depth_sync_tolerance_s: 0.02
max_rejected_windows: 3
max_path_length: 10000
# Loop closure: revisits re-measured by the engine, path/TF/map corrected (map_correction)
loop_closure: true
# Re-levelling: the map's up re-estimated from its horizontal surfaces (map_correction kind level)
relevel: true
# Streaming (GPU: window_size 16, window_overlap 4)
window_size: 8              # frames, or auto: from the device's free memory (README "Window size: auto")
window_overlap: 2
keyframe_min_disparity_px: 30.0
keyframe_max_interval: 10
align_method: median_scale_points
overlap_policy: first
output_resolution: network
confidence_mode: percentile
confidence_threshold: 10.0
use_consistency: true
scale_mode: none            # none | fixed | metric_depth (metric_depth topic) | external_trajectory (odom_frame TF)
fixed_scale: 1.0
