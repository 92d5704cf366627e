# OctomapNodelet parameters (private namespace); octomap_server's names where they mean the same.
frame_id: map
resolution: 0.05
sensor_model/hit: 0.7
sensor_model/miss: 0.4
sensor_model/min: 0.12
sensor_model/max: 0.97
sensor_model/max_range: 5.0
pointcloud_min_z: -100.0
pointcloud_max_z: 100.0
occupancy_min_z: -100.0
occupancy_max_z: 100.0
projected_map/ground: auto       # auto (lowest horizontal layer) | zero (map z = 0) | none
projected_map/min_height: 0.1    # above the ground: the floor is no obstacle
projected_map/max_height: 2.0
min_confidence: 0.0
color: false
threads: 2
store_voxel_size: 0.025
store_max_mb: 256.0
latch: false
publish_period_s: 1.0
tf_timeout_s: 0.5
integration_hold_s: 1.0          # a cloud waits for its window message at most this long (0 = not at all)
integration_delay_s: 0.1         # and is integrated this long after it
point_stride: 2
queue_size: 8
worker_nice: 0                   # > 0: integration and rebuilds yield the cores to the image path
save_path: map.bt
on_reset: clear                  # clear | keep: when CarveNodelet resets its map frame
prune_period_s: 30.0
