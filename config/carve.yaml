# CarveNodelet parameters (private namespace). Every key is documented in README.md.
map_frame: map
camera_frame: ""        # empty: the image's header.frame_id
odom_frame: ""          # set both odom_frame and base_frame to publish map->odom
base_frame: ""
publish_tf: true
engine: network         # network | groundtruth
weights: ""             # path to model.safetensors
config: ""              # config.json; empty = VGGT-1B
key_mapping: ""
device: cpu             # cpu | cuda
dtype: fp32             # fp32 | bf16 | fp16 (cuda only)
threads: 0
queue_size: 4
image_timeout_s: 5.0
