# GC-DT's reward: minus the L2 distance to the goal frame's image embedding (each
# episode's final frame when labelling). Write it under its own label name.
name: gc_dt
reward:
  name: goal_image
  normalize: false
