# A global correction of the map frame's past: a loop closure or a re-levelling. Every keyframe
# whose pose moved is listed with its corrected pose; consumers that keep keyframes (the OctoMap
# integrator) re-pose them, the rest take the new poses from here on.
std_msgs/Header header        # stamp: when the correction was made; frame_id: the map frame
string kind                   # loop | level
uint32 segment                # chain segment the corrected keyframes belong to
time stamp_a                  # loop: the older keyframe of the revisit (the image stamp)
time stamp_b                  # loop: the newer keyframe (the current place)
float64 correction_m          # largest change of a keyframe position (map units)
float64 correction_deg        # largest change of a keyframe orientation
float64 optimisation_ms       # pose graph solve (loop) or surface fit (level)
uint32 loops_accepted         # so far in this segment
uint32 loops_rejected
uint32 graph_nodes
uint32 graph_edges
time[] keyframe_stamps        # the keyframes re-posed, by their image stamps
geometry_msgs/Pose[] poses    # their corrected map <- camera optical poses
