"""coopdiff_core: CoopDiff data, body model and model code. Never imports ROS."""
