"""BEV pictures, heatmaps, PR curves and G_cs plots (matplotlib, Agg backend)."""
