//! Times a standalone WGSL compute kernel on the selected adapter: its JIT compilation (the
//! first dispatch, which llvmpipe compiles at) and then `--dispatches` timed dispatches.
//! The kernel's interface: binding 0 a read-only storage `vec4<u32>(n, reps, 0, 0)` (attmc's
//! constants are never uniform buffers: docs/gpu.md), binding 1 a
//! read-write storage `array<f32>` of `n × --reals` values (initialised to a symmetric
//! positive-definite 27×27 pattern when `--reals 729`); entry point `main`, 64 invocations
//! per workgroup. Used for the llvmpipe probes in benchmarks/README.md.
//!
//! Usage: `kernel_probe FILE.wgsl [--n 4096] [--reps 8] [--reals 729] [--dispatches 3] [--f64]`
//! (`--f64`: the storage array holds f64; `--soa`: element e of instance i at e·n + i).

use attmc::gpu::GpuContext;
use std::time::Instant;

fn arg(args: &[String], name: &str, default: u32) -> u32 {
    args.windows(2).find(|w| w[0] == name).and_then(|w| w[1].parse().ok()).unwrap_or(default)
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let file =
        args.get(1).ok_or_else(|| anyhow::anyhow!("usage: kernel_probe FILE.wgsl [--n N] [--reps R]"))?;
    let (n, reps, reals, dispatches) = (
        arg(&args, "--n", 4096),
        arg(&args, "--reps", 8),
        arg(&args, "--reals", 729),
        arg(&args, "--dispatches", 3),
    );
    let gpu = GpuContext::new()?;
    let src = std::fs::read_to_string(file)?;
    // Workgroups to launch: n over the kernel's own @workgroup_size.
    let wg: u32 = src
        .split("@workgroup_size(")
        .nth(1)
        .and_then(|r| r.split(')').next())
        .and_then(|v| v.trim().parse().ok())
        .ok_or_else(|| anyhow::anyhow!("{file}: no literal @workgroup_size(N)"))?;
    let t0 = Instant::now();
    let module = gpu.device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(file),
        source: wgpu::ShaderSource::Wgsl(src.into()),
    });
    let pipe = gpu.device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some(file),
        layout: None,
        module: &module,
        entry_point: Some("main"),
        compilation_options: Default::default(),
        cache: None,
    });
    let create = t0.elapsed().as_secs_f64();
    let soa = args.iter().any(|a| a == "--soa");
    let init: Vec<f32> = (0..n as usize * reals as usize)
        .map(|k| {
            let e = if soa { k / n as usize } else { k % reals as usize };
            let (i, j) = (e / 27, e % 27);
            if reals == 729 { if i == j { 1e-4 } else { 1e-7 / (1.0 + (i + j) as f32) } } else { 0.0 }
        })
        .collect();
    let f64_data = args.iter().any(|a| a == "--f64");
    let wide: Vec<f64> = init.iter().map(|&v| f64::from(v)).collect();
    let bytes: &[u8] = if f64_data { bytemuck::cast_slice(&wide) } else { bytemuck::cast_slice(&init) };
    let buf = gpu.storage_init("probe.p", bytes);
    let dispatch = |reps: u32| {
        let u = gpu.constants("probe.u", bytemuck::cast_slice(&[n, reps, 0u32, 0u32]));
        let bind = gpu.bind(&pipe, &[(0, &u), (1, &buf)]);
        gpu.dispatch_1d_wg(&pipe, &bind, n, wg);
    };
    let t0 = Instant::now();
    dispatch(1);
    gpu.wait()?;
    let first = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    for _ in 0..dispatches {
        dispatch(reps);
    }
    gpu.wait()?;
    let secs = t0.elapsed().as_secs_f64();
    let raw = gpu.read(&buf, bytes.len() as u64)?;
    let out: Vec<f64> = if f64_data {
        bytemuck::pod_collect_to_vec(&raw)
    } else {
        bytemuck::pod_collect_to_vec::<u8, f32>(&raw).into_iter().map(f64::from).collect()
    };
    let updates = f64::from(n) * f64::from(reps) * f64::from(dispatches);
    println!(
        "{file} (workgroup {wg}): create {create:.2} s, first dispatch (JIT) {first:.1} s, {updates:.0} instance-updates in {secs:.3} s = {:.3e}/s, p[0] of instance 0 = {:e}, finite: {}",
        updates / secs,
        out[0],
        out.iter().all(|v| v.is_finite())
    );
    Ok(())
}
