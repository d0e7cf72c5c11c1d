"""Learning: diffeomorphic matching, the pose DS, the DMP baseline, playback (no robot)."""
