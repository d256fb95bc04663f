"""Outside RL libraries driving octobench's envs as their users would (API-NOTES "Outside clients")."""
