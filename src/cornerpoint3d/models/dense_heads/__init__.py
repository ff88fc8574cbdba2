"""Dense heads: a heatmap of one keypoint per box (centre or nearest corner) + regression branches."""
