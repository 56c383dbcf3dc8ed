import tether

w = tether.World()  # sleeping=True by default
floor = w.add_plane(normal=(0, 1, 0), groups=0b01)
crate = w.add_box(half_extents=(0.5, 0.5, 0.5), position=(0, 0.5, 0), mass=10.0)
goal = w.add_box(half_extents=(1, 1, 1), position=(4, 1, 0), fixed=True, sensor=True)
ghost = w.add_sphere(radius=0.3, position=(0, 3, 0), groups=0b10, mask=0b10)  # touches nothing here
crate.apply_impulse((100.0, 0.0, 0.0))  # 10 m/s at once; apply_force acts over one step
for _ in range(180):
    w.step()
    for e in w.events():
        print(f"{e.kind} {e.body_a.id}-{e.body_b.id} sensor={e.sensor} impulse={e.impulse:.2f}")
hit = w.cast_ray((-5, 0.5, 0), (1, 0, 0), exclude=goal)  # queries see sensors unless told
print(f"ray hits body {hit.body.id} at {hit.distance:.2f} m" if hit else "ray hits nothing")
distances, ids, normals = w.cast_rays([[0, 5, 0]] * 3, [[0, -1, 0], [1, -1, 0], [-1, -1, 0]])
print(f"lidar: {distances.round(2)}, crate asleep: {crate.sleeping}, ghost at y={ghost.position[1]:.1f}")
