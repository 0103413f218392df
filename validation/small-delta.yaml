# A small pick-and-place Delta with a telescopic rod: about half the paper's lengths (docs/own-robot.md).
# Made from `deltarod params paper --out my.yaml` and edited; SI units (docs/modelling.md says what each is).
R: 0.1  # m, fixed-platform radius (O to motor joint A_i)
r: 0.03  # m, moving-platform radius (P to C_i)
a: 0.19  # m, upper-arm length
b: 0.45  # m, parallelogram bar length
h: 0.02  # m, half-width of the parallelogram (no effect on the dynamics)
alpha_deg: [0.0, 120.0, 240.0]  # deg, leg angles
m_a: 0.12  # kg, upper arm: an 80 g tube with the 40 g ball-joint housings at the elbow
a_c: 0.127  # m, its centre of mass from the motor axis (the housings pull it out from a/2 = 0.095)
I_ac: 0.00048  # kg·m², its inertia about that centre (tube 0.24e-3 + 0.08e-3 offset + housings 0.16e-3)
I_m: 0.0006  # kg·m², motor rotor (and gearbox) inertia about v_i
m_b: 0.03  # kg, one parallelogram bar (a leg has two)
m_p: 0.1  # kg, platform with a small gripper (a point at P)
l1: 0.3  # m, upper (outer) rod length
m_l1: 0.04  # kg, upper rod mass
l2: 0.26  # m, lower (inner) rod length
m_l2: 0.1  # kg, lower rod mass
c_d: 0.0  # N·s/m, rod slide viscous damping
f_v: 0.0  # N·m·s/rad, actuator viscous friction
f_c: 0.0  # N·m, actuator Coulomb friction
g: 9.81  # m/s², gravity
