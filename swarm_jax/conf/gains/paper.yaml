# Table I of the paper; values it does not give are marked (readings 3, 8).
name: paper
k_tp: 2.8      # k_ip^t   attraction to the target, eq. (10)
k_tv: 0.9      # k_iv^t   damping towards the target velocity, eq. (9)
r_tau: 50.0    # r^tau    slow-down radius, eq. (10)
k_op: 70.0     # k_kp^op  repulsion, eq. (14)
k_od: 1.4      # k_kp^odelta, eq. (14)
r_beta: 30.0   # r^beta   obstacle sensing range, eqs. (12)-(14)
k_ov: 0.0      # k_kv^o   obstacle damping, eq. (11)   -- not in Table I
c1: 0.7        # eq. (20)
c2: 1.8        # eq. (20)
k_1j: 50.0     # k_ip^{1j}, eqs. (23)-(25)
k_2j: 1.2      # k_ip^{2j}, eqs. (23)-(25)
k_jv: 1.3      # k_iv^j   link damping, eq. (21)
r0: 20.0       # r_0^alpha desired neighbour distance
r1: 10.0       # r_1^alpha "minimum desired distance", eq. (25)
r_alpha: 22.0     # r^alpha  neighbour radius, eq. (2)  -- not in Table I: calibrated
                  # (swarm-calibrate sweep=calibration_formation, docs/calibration.md); must
                  # exceed r0
