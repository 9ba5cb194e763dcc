"""radar_diffusion_ros: dense LiDAR-like point clouds from a single-chip mmWave radar.

Implements Zhang et al., "Towards Dense and Accurate Radar Perception Via Efficient Cross-Modal
Diffusion Model": range-azimuth heatmaps from raw TI AWR1843 ADC frames, a one-step consistency
model (distilled from an EDM diffusion model) predicting a LiDAR bird's-eye view, and ROS 2 nodes.
"""

__version__ = "0.1.0"
