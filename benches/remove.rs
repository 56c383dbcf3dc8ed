//! Removal cost: removing half of n bodies one by one, for n from 5,000 to
//! 20,000, after a step (so the contact cache holds a contact per body to
//! renumber), and the one compaction pass removal leaves for the next step.
//! Linear removal shows as a time per removal that does not grow with n. Run with `cargo bench --bench remove`.

use criterion::{criterion_group, criterion_main, BatchSize, BenchmarkId, Criterion, Throughput};
use tether::{BodyDesc, BodyHandle, Shape, Vec3, World, WorldConfig};

/// n balls resting on a floor in a square grid, stepped once.
fn world(n: usize) -> (World, Vec<BodyHandle>) {
    let mut w = World::new(WorldConfig::default()).unwrap();
    w.add_body(&BodyDesc::fixed(Shape::Plane { normal: Vec3::Y })).unwrap();
    let side = (n as f32).sqrt().ceil() as usize;
    let balls = (0..n)
        .map(|i| {
            let at = Vec3::new((i % side) as f32 * 1.5, 0.5, (i / side) as f32 * 1.5);
            w.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.5 }).position(at)).unwrap()
        })
        .collect();
    w.step(1.0 / 60.0).unwrap();
    (w, balls)
}

fn remove_half(c: &mut Criterion) {
    let mut group = c.benchmark_group("remove_half");
    group.sample_size(10);
    for n in [5_000, 10_000, 20_000] {
        group.throughput(Throughput::Elements((n / 2) as u64));
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, &n| {
            b.iter_batched(
                || world(n),
                |(mut w, balls)| {
                    // Every other ball, from the middle outwards in both directions.
                    let mid = n / 2;
                    for k in (0..mid).step_by(2) {
                        w.remove_body(balls[mid + k]).unwrap();
                        w.remove_body(balls[mid - 1 - k]).unwrap();
                    }
                    // The work the next step would do: drop the removed
                    // entries and renumber the contact cache.
                    w.compact();
                    w
                },
                BatchSize::LargeInput,
            );
        });
    }
    group.finish();
}

criterion_group!(benches, remove_half);
criterion_main!(benches);
