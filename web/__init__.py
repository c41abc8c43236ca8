"""Static dashboard and phone camera page, served by app/."""
