# One per camera image: which view template the local view cells matched (or created).
# Same fields as OpenRatSLAM's ratslam_ros/ViewTemplate (MD5 a3978e682f73dc18ef3727352b92d92e).
Header header
uint32 current_id
float64 relative_rad
