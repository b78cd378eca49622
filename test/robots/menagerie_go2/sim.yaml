# Controller tuning of the Menagerie Go2 over config/sim.yaml. Its legs carry more than half
# of its 15.2 kg (the base is 6.9 kg): with the default vertical push gain the jumps fall
# 6-7 % short of the planned apex (landing within 2 cm); twice the gain brings them within 1 %.
push:
  kp_pos: [300.0, 300.0, 600.0]   # [1/s^2] x, y, z
