//! Invariant: tch is linked to a working libtorch: a forward pass, a backward pass that reaches
//! every parameter, and Adam steps that reduce the loss, on the CPU, reproducibly for a seed.
//!
//! One test function on purpose: libtorch's random generator is process-global, so two tests
//! seeding it on parallel threads would race.
use pour_learner::selfcheck::fit_regression;

#[test]
fn adam_steps_reduce_the_loss_reproducibly() {
    tch::set_num_threads(1);
    let report = fit_regression(0, 300).expect("libtorch runs");
    assert!(report.first_grad_abs_sum > 0.0, "no gradient: {report:?}");
    assert!(report.loss_before.is_finite() && report.loss_after.is_finite());
    assert!(
        report.loss_after < report.loss_before / 10.0,
        "loss did not fall tenfold: {report:?}"
    );

    let again = fit_regression(0, 300).unwrap();
    assert_eq!(report, again, "same seed, same thread count: same run");
    let other = fit_regression(1, 300).unwrap();
    assert_ne!(report.loss_after, other.loss_after, "the seed is ignored");
}
