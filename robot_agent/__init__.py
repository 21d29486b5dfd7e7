"""The robot-side process: adapters, smart sensor, hold-last-command (DESIGN.md section 3)."""
