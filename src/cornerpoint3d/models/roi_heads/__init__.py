"""RoI (second-stage) heads: EdgeHead and its parts."""
