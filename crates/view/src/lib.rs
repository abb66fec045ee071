//! Local view cells: OpenRatSLAM's view template matching (image -> template id, relative_rad).
