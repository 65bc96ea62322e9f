"""PyBullet scene pieces: the replayed human actor and the shared scene set-up."""
