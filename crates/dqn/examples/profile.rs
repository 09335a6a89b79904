//! Breakdown of a batch-32 training step of the paper's network.
use burn::optim::{AdamConfig, GradientsParams};
use burn::prelude::*;
use burn::tensor::TensorData;
use ipp_dqn::QNetConfig;
use std::time::Instant;

fn main() -> Result<(), ipp_dqn::DqnError> {
    // IPP_BACKEND=libtorch (in a `--features tch` build) profiles LibTorch.
    let backend: ipp_dqn::Backend = match std::env::var("IPP_BACKEND") {
        Ok(name) => name.parse()?,
        Err(_) => ipp_dqn::Backend::Flex,
    };
    let device = backend.device()?;
    device.seed(0);
    let ad = device.clone().autodiff();
    let cfg = QNetConfig::paper(3, 2);
    let mut online = cfg.init(&ad);
    let target = online.valid();
    let mut optim = AdamConfig::new().init();
    let b = 32;
    let planes: Vec<f32> = (0..b * 3 * 1024)
        .map(|i| ((i * 7919) % 1000) as f32 / 1000.0)
        .collect();
    let sc: Vec<f32> = vec![0.5; b];
    let reps = 6;
    let (mut tf, mut of, mut bw, mut op) = (0.0, 0.0, 0.0, 0.0);
    for r in 0..reps + 1 {
        let t = Instant::now();
        let p = Tensor::<4>::from_data(TensorData::new(planes.clone(), [b, 3, 32, 32]), &device);
        let s = Tensor::<2>::from_data(TensorData::new(sc.clone(), [b, 1]), &device);
        let q = target.forward(p, s).max_dim(1);
        let _ = q.into_data();
        let t1 = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let p = Tensor::<4>::from_data(TensorData::new(planes.clone(), [b, 3, 32, 32]), &ad);
        let s = Tensor::<2>::from_data(TensorData::new(sc.clone(), [b, 1]), &ad);
        let loss = online.forward(p, s).mean();
        let _ = loss.clone().into_data();
        let t2 = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let g = loss.backward();
        let grads = GradientsParams::from_grads(g, &online);
        let t3 = t.elapsed().as_secs_f64();
        let t = Instant::now();
        online = optim.step(1e-4, online, grads);
        let t4 = t.elapsed().as_secs_f64();
        if r > 0 {
            tf += t1;
            of += t2;
            bw += t3;
            op += t4;
        }
    }
    let n = reps as f64;
    println!(
        "{backend}, {} rayon threads: target fwd {:.1} ms, online fwd {:.1} ms, backward {:.1} ms, adam {:.1} ms",
        rayon::current_num_threads(),
        tf / n * 1e3,
        of / n * 1e3,
        bw / n * 1e3,
        op / n * 1e3
    );
    Ok(())
}
