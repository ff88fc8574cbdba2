"""Dense heads: a heatmap of one anchor point per box (centre or nearest corner) + regression branches."""
