import tether

w = tether.World(gravity=(0.0, -9.81, 0.0), dt=1 / 60)
w.add_plane(normal=(0, 1, 0), offset=0.0)
balls = [w.add_sphere(radius=0.25, position=(0.6 * i, 1.0 + i, 0), mass=1.0) for i in range(3)]
pivot = w.add_sphere(radius=0.05, position=(0, 4, 0), fixed=True)
bob = w.add_sphere(radius=0.2, position=(1.5, 4, 0), mass=2.0)
rope = w.add_distance_constraint(pivot, bob, anchor_a=(0, 0, 0), anchor_b=(0, 0, 0))
w.step(steps=120)  # two seconds in Rust, with the GIL released
for ball in balls:
    x, y, z = ball.position
    print(f"ball {ball.id}: x={x:.3f} y={y:.3f} z={z:.3f}")
print(f"bob at {bob.position[0]:.3f}, {bob.position[1]:.3f}; rope stretched {rope.violation:.1e} m")
print(f"t = {w.time:.2f} s, positions array {w.positions().shape}, {len(w.contacts())} contacts")
