//! Results do not depend on the number of threads: every sum is a gather over a list in a
//! fixed order and each pair term is computed once by its owner, so 1 and 3 threads must
//! give the same state bit for bit.

use grainsph::sph::bench::block;

fn run(threads: usize) -> grainsph::sph::Particles {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool");
    pool.install(|| {
        // 12^3 jittered block settling in a frictional box (walls, corners, free top).
        let mut s = block(1728, 1.1).expect("solver");
        for _ in 0..15 {
            s.step().expect("step");
        }
        // Shear it by hand (up to 1 mm, several skins) so that a rebuild and re-sort fall
        // inside the run as well.
        let rebuilds = s.diagnostics().rebuilds;
        for x in s.particles_mut().x.iter_mut() {
            x[2] += 0.05 * x[0];
        }
        for _ in 0..5 {
            s.step().expect("step");
        }
        assert!(s.diagnostics().rebuilds > rebuilds, "no rebuild in the run");
        s.particles().clone()
    })
}

#[test]
fn one_and_three_threads_give_the_same_state_bit_for_bit() {
    let (a, b) = (run(1), run(3));
    assert_eq!(a.id, b.id);
    assert_eq!(a.x, b.x);
    assert_eq!(a.v, b.v);
    assert_eq!(a.rho, b.rho);
    assert_eq!(a.e, b.e);
}
