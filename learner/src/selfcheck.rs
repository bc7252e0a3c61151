//! A small, real training run that proves tch and libtorch work on this machine.
use tch::nn::{self, Module, OptimizerConfig};
use tch::{Device, Kind, Tensor};

/// What [`fit_regression`] measured.
#[derive(Debug, Clone, PartialEq)]
pub struct FitReport {
    /// Mean squared error of the untrained network on the data.
    pub loss_before: f64,
    /// Mean squared error after training.
    pub loss_after: f64,
    /// Adam steps taken.
    pub steps: usize,
    /// Sum of absolute gradient values after the first backward pass (0 would mean autograd is
    /// not connected to the parameters).
    pub first_grad_abs_sum: f64,
    /// Threads libtorch uses for intra-op parallelism.
    pub threads: i32,
    /// Whether libtorch sees a CUDA device.
    pub cuda_available: bool,
}

/// Errors of the self-check.
#[derive(Debug, thiserror::Error)]
pub enum SelfCheckError {
    /// libtorch raised an error (wrapped by tch).
    #[error("libtorch error: {0}")]
    Torch(#[from] tch::TchError),
}

/// Fits a 2-64-64-1 MLP to `y = sin(3 x0) + 0.5 x1` on 256 fixed points with Adam (lr 1e-2),
/// on the CPU, deterministically for `seed`.
pub fn fit_regression(seed: i64, steps: usize) -> Result<FitReport, SelfCheckError> {
    tch::manual_seed(seed);
    let device = Device::Cpu;
    let vs = nn::VarStore::new(device);
    let root = vs.root();
    let net = nn::seq()
        .add(nn::linear(&root / "l1", 2, 64, Default::default()))
        .add_fn(|x| x.relu())
        .add(nn::linear(&root / "l2", 64, 64, Default::default()))
        .add_fn(|x| x.relu())
        .add(nn::linear(&root / "l3", 64, 1, Default::default()));
    let x = Tensor::f_rand([256, 2], (Kind::Float, device))? * 2.0 - 1.0;
    let y = (x.f_select(1, 0)? * 3.0).f_sin()? + x.f_select(1, 1)? * 0.5;
    let y = y.f_unsqueeze(1)?;
    let mse = |net: &nn::Sequential| -> Result<Tensor, tch::TchError> {
        net.forward(&x).f_mse_loss(&y, tch::Reduction::Mean)
    };

    let loss_before = mse(&net)?.f_double_value(&[])?;
    let mut opt = nn::Adam::default().build(&vs, 1e-2)?;
    let mut first_grad_abs_sum = 0.0;
    for step in 0..steps {
        let loss = mse(&net)?;
        opt.zero_grad();
        loss.f_backward()?;
        if step == 0 {
            for var in vs.trainable_variables() {
                first_grad_abs_sum += var
                    .grad()
                    .f_abs()?
                    .f_sum(Kind::Double)?
                    .f_double_value(&[])?;
            }
        }
        opt.step();
    }
    let loss_after = mse(&net)?.f_double_value(&[])?;
    Ok(FitReport {
        loss_before,
        loss_after,
        steps,
        first_grad_abs_sum,
        threads: tch::get_num_threads(),
        cuda_available: tch::Cuda::is_available(),
    })
}
