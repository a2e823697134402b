# --- swarm_jax/conf/model/<name>.yaml (the reading)
name: <name>
obstacle_sum: mean
obstacle_damping_sign: 1
rotation: True
rotation_gain_force: per_obstacle
rotation_gain_norm: vector_sum
link_kd: zero_at_r0
link_kd_sign: force

# --- swarm_jax/conf/limits/paper.yaml (the actuator limits)
# @package sim
v_max: 2.0
u_max: 0.25

# --- gains not in Table I (swarm_jax/conf/gains/paper.yaml)
r_alpha: 22.0
k_ov: 0.0
