# --- swarm_jax/conf/model/<name>.yaml (the reading)
name: <name>
obstacle_sum: sum
obstacle_damping_sign: 1
rotation: True
rotation_gain_force: sum_sensed
rotation_gain_norm: vector_sum
link_kd: zero_at_r0
link_kd_sign: force

# --- swarm_jax/conf/limits/paper.yaml (the actuator limits)
# @package sim
v_max: 2.0
u_max: 0.25

# --- gains not in Table I (swarm_jax/conf/gains/paper.yaml)
r_alpha: 20.5
k_ov: 0.0
