//! Tests of the fused LSTM: finite differences, agreement with an LSTM composed from candle's
//! own operations, a step computed by hand, and the Keras initialisation.

use super::*;
use approx::assert_abs_diff_eq;
use candle_core::backprop::GradStore;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const CPU: Device = Device::Cpu;

fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

fn random(rng: &mut impl Rng, count: usize) -> Vec<f64> {
    uniform(rng, 1.0, count)
}

/// The elements of `t`, as f64.
fn values(t: &Tensor) -> Vec<f64> {
    t.to_dtype(DType::F64)
        .unwrap()
        .flatten_all()
        .unwrap()
        .to_vec1()
        .unwrap()
}

/// Plain weights of a small layer, and the sizes of its tests.
#[derive(Clone)]
struct Case {
    batch: usize,
    time: usize,
    input: usize,
    units: usize,
    x: Vec<f64>,
    kernel: Vec<f64>,
    recurrent: Vec<f64>,
    bias: Vec<f64>,
}

impl Case {
    /// Random weights in [-1, 1): larger than Keras's, so that the gates leave their linear
    /// range and every term of the derivative matters.
    fn random(seed: u64, batch: usize, time: usize, input: usize, units: usize) -> Self {
        let mut rng = rng(seed);
        let g = 4 * units;
        Self {
            batch,
            time,
            input,
            units,
            x: random(&mut rng, batch * time * input),
            kernel: random(&mut rng, input * g),
            recurrent: random(&mut rng, units * g),
            bias: random(&mut rng, g),
        }
    }

    fn layer(&self) -> Lstm {
        let g = 4 * self.units;
        let var = |v: &[f64], shape: &[usize]| Var::from_slice(v, shape, &CPU).unwrap();
        Lstm::from_vars(
            "lstm",
            var(&self.kernel, &[self.input, g]),
            var(&self.recurrent, &[self.units, g]),
            var(&self.bias, &[g]),
        )
        .unwrap()
    }

    fn x(&self) -> Var {
        Var::from_slice(&self.x, (self.batch, self.time, self.input), &CPU).unwrap()
    }

    fn output_len(&self, output: LstmOutput) -> usize {
        match output {
            LstmOutput::Sequence => self.batch * self.time * self.units,
            LstmOutput::Last => self.batch * self.units,
        }
    }
}

/// The scalar `sum(output * weights)` whose gradients the tests compare.
fn weighted_sum(output: &Tensor, weights: &[f64]) -> Tensor {
    let w = Tensor::from_slice(weights, output.shape(), &CPU).unwrap();
    output.mul(&w).unwrap().sum_all().unwrap()
}

/// The loss of the fused layer at `case`.
fn fused_loss(case: &Case, output: LstmOutput, weights: &[f64]) -> f64 {
    let x = Tensor::from_slice(&case.x, (case.batch, case.time, case.input), &CPU).unwrap();
    let y = case.layer().forward(&x, output).unwrap();
    weighted_sum(&y, weights).to_scalar().unwrap()
}

/// The gradients `[dx, d kernel, d recurrent, d bias]` from a backward pass.
fn gradients(grads: &GradStore, x: &Var, layer: &Lstm) -> [Vec<f64>; 4] {
    let get = |v: &Var| values(grads.get(v.as_tensor()).expect("a gradient"));
    [
        get(x),
        get(&layer.kernel),
        get(&layer.recurrent_kernel),
        get(&layer.bias),
    ]
}

/// An LSTM composed from candle's own operations, step by step.
fn reference(layer: &Lstm, x: &Tensor, output: LstmOutput) -> Tensor {
    let (batch, time, _) = x.dims3().unwrap();
    let n = layer.units();
    let sigmoid = |z: &Tensor, block: usize| candle_nn::ops::sigmoid(&z.narrow(1, block * n, n)?);
    let mut h = Tensor::zeros((batch, n), DType::F64, &CPU).unwrap();
    let mut c = h.clone();
    let mut outputs = Vec::with_capacity(time);
    for t in 0..time {
        let x_t = x.narrow(1, t, 1).unwrap().squeeze(1).unwrap();
        let z = x_t
            .matmul(layer.kernel.as_tensor())
            .unwrap()
            .add(&h.matmul(layer.recurrent_kernel.as_tensor()).unwrap())
            .unwrap()
            .broadcast_add(layer.bias.as_tensor())
            .unwrap();
        let (i, f, o) = (
            sigmoid(&z, 0).unwrap(),
            sigmoid(&z, 1).unwrap(),
            sigmoid(&z, 3).unwrap(),
        );
        let g = z.narrow(1, 2 * n, n).unwrap().tanh().unwrap();
        c = f.mul(&c).unwrap().add(&i.mul(&g).unwrap()).unwrap();
        h = o.mul(&c.tanh().unwrap()).unwrap();
        outputs.push(h.unsqueeze(1).unwrap());
    }
    match output {
        LstmOutput::Sequence => Tensor::cat(&outputs, 1).unwrap(),
        LstmOutput::Last => h,
    }
}

#[test]
fn gradients_match_finite_differences() {
    for output in [LstmOutput::Sequence, LstmOutput::Last] {
        let case = Case::random(7, 2, 5, 3, 4);
        let weights = random(&mut rng(8), case.output_len(output));

        let layer = case.layer();
        let x = case.x();
        let y = layer.forward(x.as_tensor(), output).unwrap();
        let analytic = gradients(&weighted_sum(&y, &weights).backward().unwrap(), &x, &layer);

        // Central differences, one coordinate of one tensor at a time.
        let h = 1e-6;
        type Field = fn(&mut Case) -> &mut Vec<f64>;
        let fields: [(&str, Field); 4] = [
            ("x", |c| &mut c.x),
            ("kernel", |c| &mut c.kernel),
            ("recurrent", |c| &mut c.recurrent),
            ("bias", |c| &mut c.bias),
        ];
        for ((name, field), analytic) in fields.iter().zip(&analytic) {
            assert_eq!(analytic.len(), field(&mut case.clone()).len());
            for (k, &analytic) in analytic.iter().enumerate() {
                let (mut up, mut down) = (case.clone(), case.clone());
                field(&mut up)[k] += h;
                field(&mut down)[k] -= h;
                let numeric = (fused_loss(&up, output, &weights)
                    - fused_loss(&down, output, &weights))
                    / (2.0 * h);
                let error = (analytic - numeric).abs() / numeric.abs().max(1e-3);
                assert!(
                    error < 1e-6,
                    "{output:?} d{name}[{k}]: analytic {analytic} vs numeric {numeric}"
                );
            }
        }
    }
}

#[test]
fn agrees_with_an_lstm_composed_from_candle_operations() {
    // Batch 2 and 3, a one-step sequence, and a longer one.
    for (seed, batch, time, input, units) in [(1, 2, 5, 3, 4), (2, 3, 1, 2, 3), (3, 1, 12, 6, 5)] {
        for output in [LstmOutput::Sequence, LstmOutput::Last] {
            let case = Case::random(seed, batch, time, input, units);
            let weights = random(&mut rng(seed + 100), case.output_len(output));
            let layer = case.layer();
            let x = case.x();

            let fused = layer.forward(x.as_tensor(), output).unwrap();
            let composed = reference(&layer, x.as_tensor(), output);
            assert_eq!(fused.dims(), composed.dims());
            for (a, b) in values(&fused).iter().zip(values(&composed)) {
                assert_abs_diff_eq!(*a, b, epsilon = 1e-12);
            }

            let fused_grads = gradients(
                &weighted_sum(&fused, &weights).backward().unwrap(),
                &x,
                &layer,
            );
            let composed_grads = gradients(
                &weighted_sum(&composed, &weights).backward().unwrap(),
                &x,
                &layer,
            );
            for (fused, composed) in fused_grads.iter().zip(&composed_grads) {
                assert_eq!(fused.len(), composed.len());
                for (a, b) in fused.iter().zip(composed) {
                    assert_abs_diff_eq!(*a, *b, epsilon = 1e-10);
                }
            }
        }
    }
}

#[test]
fn a_single_step_matches_the_hand_computation() {
    // units 1, input 1, x = 2, kernel [0, 0.3, ln(3)/4, ln(3)/2], bias [0, 1, 0, 0]:
    //   z = [0, 1.6, ln(3)/2, ln(3)]
    //   i = sigmoid(0) = 1/2, g = tanh(ln(3)/2) = (3 - 1)/(3 + 1) = 1/2,
    //   o = sigmoid(ln 3) = 3/4, f = sigmoid(1.6) (multiplies c_{-1} = 0: no effect)
    //   c = f * 0 + i * g = 1/4, h = o tanh(1/4) = 0.75 * 0.24491866240370913 = 0.18368899680278183
    // With loss = h (dh = 1):
    //   dZ_o = tanh(c) o (1 - o) = 0.24491866240370913 * 3/16 = 0.04592224920069546
    //   dc   = o (1 - tanh(c)^2) = 0.7050111366047835
    //   dZ_i = dc g i (1 - i) = dc / 8 = 0.08812639207559794
    //   dZ_g = dc i (1 - g^2) = dc * 3/8 = 0.26437917622679385
    //   dZ_f = dc c_{-1} f (1 - f) = 0
    //   d bias = dZ, d kernel = x dZ = 2 dZ, d recurrent = h_{-1} dZ = 0,
    //   dx = kernel . dZ = ln(3)/4 dZ_g + ln(3)/2 dZ_o
    let ln3 = 3f64.ln();
    let kernel = Var::new(&[[0.0, 0.3, ln3 / 4.0, ln3 / 2.0]], &CPU).unwrap();
    let recurrent = Var::new(&[[0.7f64, -0.2, 0.4, 0.9]], &CPU).unwrap();
    let bias = Var::new(&[0.0f64, 1.0, 0.0, 0.0], &CPU).unwrap();
    let layer = Lstm::from_vars("one", kernel, recurrent, bias).unwrap();
    let x = Var::new(&[[[2.0f64]]], &CPU).unwrap();
    let h = layer.forward(x.as_tensor(), LstmOutput::Last).unwrap();
    assert_eq!(h.dims(), &[1, 1]);
    assert_abs_diff_eq!(values(&h)[0], 0.18368899680278183, epsilon = 1e-15);

    let [dx, d_kernel, d_recurrent, d_bias] =
        gradients(&h.sum_all().unwrap().backward().unwrap(), &x, &layer);
    let dz = [
        0.08812639207559794,
        0.0,
        0.26437917622679385,
        0.04592224920069546,
    ];
    for k in 0..4 {
        assert_abs_diff_eq!(d_bias[k], dz[k], epsilon = 1e-15);
        assert_abs_diff_eq!(d_kernel[k], 2.0 * dz[k], epsilon = 1e-15);
        assert_eq!(d_recurrent[k], 0.0);
    }
    assert_abs_diff_eq!(
        dx[0],
        ln3 / 4.0 * dz[2] + ln3 / 2.0 * dz[3],
        epsilon = 1e-15
    );
}

#[test]
fn f32_agrees_with_f64() {
    // Batch 1 takes the vector-matrix kernels, batch 2 the matrix products; 5 units leave a
    // tail of 4 gate columns after the 8-wide blocks.
    for (batch, units) in [(2, 6), (1, 6), (1, 5)] {
        let case = Case::random(4, batch, 30, 5, units);
        let layer64 = case.layer();
        let to32 = |v: &Var| Var::from_tensor(&v.to_dtype(DType::F32).unwrap()).unwrap();
        let layer32 = Lstm::from_vars(
            "lstm",
            to32(&layer64.kernel),
            to32(&layer64.recurrent_kernel),
            to32(&layer64.bias),
        )
        .unwrap();
        let x64 = case.x();
        let x32 = to32(&x64);
        let weights = random(&mut rng(5), case.output_len(LstmOutput::Sequence));
        let y64 = layer64
            .forward(x64.as_tensor(), LstmOutput::Sequence)
            .unwrap();
        let y32 = layer32
            .forward(x32.as_tensor(), LstmOutput::Sequence)
            .unwrap();
        assert_eq!(y32.dtype(), DType::F32);
        for (a, b) in values(&y32).iter().zip(values(&y64)) {
            assert_abs_diff_eq!(*a, b, epsilon = 1e-5);
        }
        let loss32 = weighted_sum(&y32.to_dtype(DType::F64).unwrap(), &weights);
        let g32 = gradients(&loss32.backward().unwrap(), &x32, &layer32);
        let g64 = gradients(
            &weighted_sum(&y64, &weights).backward().unwrap(),
            &x64,
            &layer64,
        );
        for (a, b) in g32.iter().zip(&g64) {
            for (a, b) in a.iter().zip(b) {
                assert_abs_diff_eq!(*a, *b, epsilon = 1e-4);
            }
        }
    }
}

#[test]
fn a_constant_input_gets_no_gradient_and_backward_can_run_twice() {
    let case = Case::random(6, 2, 4, 3, 2);
    let layer = case.layer();
    let x = Tensor::from_slice(&case.x, (2, 4, 3), &CPU).unwrap();
    let y = layer.forward(&x, LstmOutput::Last).unwrap();
    let loss = y.sqr().unwrap().sum_all().unwrap();
    let first = loss.backward().unwrap();
    let second = loss.backward().unwrap();
    assert!(first.get(&x).is_none());
    for var in layer.vars() {
        let (a, b) = (first.get(var).unwrap(), second.get(var).unwrap());
        assert_eq!(values(a), values(b));
    }
}

#[test]
fn bad_inputs_are_errors() {
    let layer = Case::random(1, 1, 2, 3, 2).layer();
    let wrong_width = Tensor::zeros((1, 2, 4), DType::F64, &CPU).unwrap();
    assert!(layer.forward(&wrong_width, LstmOutput::Last).is_err());
    let empty = Tensor::zeros((1, 0, 3), DType::F64, &CPU).unwrap();
    assert!(layer.forward(&empty, LstmOutput::Sequence).is_err());
    let not_3d = Tensor::zeros((2, 3), DType::F64, &CPU).unwrap();
    assert!(layer.forward(&not_3d, LstmOutput::Last).is_err());
    let f32_input = Tensor::zeros((1, 2, 3), DType::F32, &CPU).unwrap();
    assert!(layer.forward(&f32_input, LstmOutput::Last).is_err());

    let var = |shape: &[usize]| Var::zeros(shape, DType::F64, &CPU).unwrap();
    assert!(Lstm::from_vars("bad", var(&[3, 8]), var(&[2, 7]), var(&[8])).is_err());
    assert!(Lstm::from_vars("bad", var(&[3, 8]), var(&[2, 8]), var(&[7])).is_err());
    let f32_bias = Var::zeros(8, DType::F32, &CPU).unwrap();
    assert!(Lstm::from_vars("bad", var(&[3, 8]), var(&[2, 8]), f32_bias).is_err());
    assert!(Lstm::keras_init("bad", 0, 3, &mut rng(0), DType::F64, &CPU).is_err());
    assert!(Lstm::from_vars("bad", var(&[0, 8]), var(&[2, 8]), var(&[8])).is_err());

    // Public fields replaced by ill-shaped variables are caught at the forward pass.
    let mut broken = layer.clone();
    broken.recurrent_kernel = var(&[8, 2]);
    let x = Tensor::zeros((1, 2, 3), DType::F64, &CPU).unwrap();
    assert!(broken.forward(&x, LstmOutput::Last).is_err());
    broken.kernel = Var::zeros((), DType::F64, &CPU).unwrap();
    assert_eq!(broken.input_size(), 0);
    assert!(broken.forward(&x, LstmOutput::Last).is_err());
}

#[test]
fn keras_init_has_unit_forget_bias_orthogonal_rows_and_glorot_limits() {
    let (input, units) = (100, 120);
    let layer = Lstm::keras_init("trunk", input, units, &mut rng(3), DType::F64, &CPU).unwrap();
    assert_eq!(layer.parameter_count(), 4 * units * (input + units + 1));
    assert_eq!(layer.units(), units);
    assert_eq!(layer.input_size(), input);

    // Bias: the forget block [units, 2 units) is one, the rest zero.
    let bias = values(layer.bias.as_tensor());
    for (k, b) in bias.iter().enumerate() {
        let expected = if (units..2 * units).contains(&k) {
            1.0
        } else {
            0.0
        };
        assert_eq!(*b, expected, "bias[{k}]");
    }

    // Kernel: uniform in [-l, l], l = sqrt(6 / (fan_in + fan_out)), variance l^2 / 3.
    let limit = (6.0 / (input + 4 * units) as f64).sqrt();
    let kernel = values(layer.kernel.as_tensor());
    assert!(kernel.iter().all(|w| w.abs() <= limit));
    let variance = kernel.iter().map(|w| w * w).sum::<f64>() / kernel.len() as f64;
    assert!(
        (variance / (limit * limit / 3.0) - 1.0).abs() < 0.03,
        "{variance}"
    );

    // Recurrent kernel: (units, 4 units) with orthonormal rows, K K^T = I.
    let k = layer.recurrent_kernel.as_tensor();
    let gram = k.matmul(&k.t().unwrap()).unwrap();
    let gram: Vec<Vec<f64>> = gram.to_vec2().unwrap();
    for (r, row) in gram.iter().enumerate() {
        for (c, v) in row.iter().enumerate() {
            assert_abs_diff_eq!(*v, if r == c { 1.0 } else { 0.0 }, epsilon = 1e-12);
        }
    }

    // The same seed gives the same layer; f32 holds the same numbers rounded.
    let again = Lstm::keras_init("trunk", input, units, &mut rng(3), DType::F32, &CPU).unwrap();
    for (a, b) in layer.vars().iter().zip(again.vars()) {
        for (a, b) in values(a).iter().zip(values(b)) {
            assert_abs_diff_eq!(*a, b, epsilon = 1e-6);
        }
    }
}

#[test]
fn names_copies_and_shapes() {
    let layer = Lstm::keras_init("trunk.0", 3, 2, &mut rng(1), DType::F32, &CPU).unwrap();
    let names: Vec<String> = layer.named_vars().into_iter().map(|(n, _)| n).collect();
    assert_eq!(
        names,
        ["trunk.0.kernel", "trunk.0.recurrent_kernel", "trunk.0.bias"]
    );
    let copy = layer.deep_copy().unwrap();
    copy.bias
        .set(&Tensor::zeros(8, DType::F32, &CPU).unwrap())
        .unwrap();
    assert_eq!(values(&layer.bias)[2], 1.0);

    let x = Tensor::zeros((2, 5, 3), DType::F32, &CPU).unwrap();
    let seq = layer.forward(&x, LstmOutput::Sequence).unwrap();
    assert_eq!(seq.dims(), &[2, 5, 2]);
    let last = layer.forward(&x, LstmOutput::Last).unwrap();
    assert_eq!(last.dims(), &[2, 2]);
    // The last output is the sequence's last step.
    let tail = seq.narrow(1, 4, 1).unwrap().squeeze(1).unwrap();
    assert_eq!(values(&tail), values(&last));
}

/// Two stacked layers (the trunk's shape: every step into the second layer, its last step
/// out) over `x`, f32, and the gradients of `sum(row 0 of the output * weights)`: the loss the
/// book's actor takes on a stacked `[s; s']` pass, which reads row 0 only.
fn stacked_trunk_gradients(layers: &[Lstm; 2], x: &Tensor, weights: &[f32]) -> Vec<Vec<f32>> {
    let h = layers[0].forward(x, LstmOutput::Sequence).unwrap();
    let out = layers[1].forward(&h, LstmOutput::Last).unwrap();
    let w = Tensor::from_slice(weights, (1, weights.len()), &CPU).unwrap();
    let loss = out
        .narrow(0, 0, 1)
        .unwrap()
        .mul(&w)
        .unwrap()
        .sum_all()
        .unwrap();
    let grads = loss.backward().unwrap();
    let mut all = vec![out.flatten_all().unwrap().to_vec1().unwrap()];
    for layer in layers {
        for v in layer.vars() {
            let g = grads.get(v.as_tensor()).expect("a gradient");
            all.push(g.flatten_all().unwrap().to_vec1().unwrap());
        }
    }
    all
}

#[test]
fn a_batch_of_two_gives_each_row_its_batch_of_one_results_and_skips_a_row_without_gradient() {
    // Units whose gate columns take every block width of the two-row kernel (48, 40 = 32 + 8,
    // 20 = 16 + 4 one at a time).
    for units in [12, 10, 5] {
        let mut r = rng(units as u64);
        let layers = [
            Lstm::keras_init("a", 3, units, &mut r, DType::F32, &CPU).unwrap(),
            Lstm::keras_init("b", units, 7, &mut r, DType::F32, &CPU).unwrap(),
        ];
        let (time, input) = (6, 3);
        let rows: Vec<f32> = random(&mut r, 2 * time * input)
            .iter()
            .map(|&v| v as f32)
            .collect();
        let pair = Tensor::from_slice(&rows, (2, time, input), &CPU).unwrap();
        let first = pair.narrow(0, 0, 1).unwrap().contiguous().unwrap();
        let second = pair.narrow(0, 1, 1).unwrap().contiguous().unwrap();
        let weights: Vec<f32> = (0..7).map(|k| 0.5 - 0.2 * k as f32).collect();
        let both = stacked_trunk_gradients(&layers, &pair, &weights);
        let alone = stacked_trunk_gradients(&layers, &first, &weights);
        let other = stacked_trunk_gradients(&layers, &second, &weights);
        // The outputs: row 0 as alone, row 1 as the second window alone, to the bit.
        assert_eq!(
            both[0],
            [alone[0].clone(), other[0].clone()].concat(),
            "{units} units"
        );
        // The weights' gradients: only row 0 has one, so they are the single row's.
        assert_eq!(both[1..], alone[1..], "{units} units");
    }
}
