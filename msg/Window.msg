# One window of the CARVE pipeline after alignment into the map frame.
std_msgs/Header header        # stamp: the window's last frame; frame_id: the map frame
uint32 window_id
string engine                 # which engine produced it: vggt, carve, tiny, groundtruth
time[] frame_stamps           # source image stamps, in window order
geometry_msgs/Pose[] poses    # map <- camera optical frame, one per frame
float64[] fx                  # intrinsics of the published depth images, one per frame
float64[] fy
float64[] cx
float64[] cy
bool intrinsics_calibrated    # fx..cy are the calibration (~intrinsics, camera_info), else the
                              # network's own estimate
float64[] focal_error         # with intrinsics_calibrated: the network's fx / calibrated fx - 1
float64[] fov_x_estimated_deg # the network's own horizontal field of view, one per frame
uint32 width                  # size of the published depth images
uint32 height
float64 scale                 # factor from the window's normalised units to map units
string scale_mode             # none | fixed | depth | trajectory
float64 alignment_residual    # robust RMS residual of the shared-frame alignment (map units)
uint32 alignment_inliers
uint32 segment                # chain segment: +1 after every reset and every recovery
bool new_segment              # this window starts a segment (see segment_reason)
bool map_reset                # the map frame was defined anew (start, ~reset, time jump back,
                              # image size change): a map built so far no longer fits; published
                              # before this window's clouds
string map_up_source          # with map_reset: where the map's up came from (imu | images), or
                              # odom / camera for those ~map_alignment modes
string segment_reason         # start | reset: <why> | recovery after N rejected windows: <why>
bool rejected                 # true: the window was not integrated (see reject_reason)
string reject_reason
float64 inference_ms          # the engine's forward pass
float64 alignment_ms          # aligning the window into the map
float64 output_ms             # building the per-frame outputs (depth, intrinsics, masks)
