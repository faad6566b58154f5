//! A compiled expression program: the form in which a model written as a
//! file (its `f`, `G` of eq. (1), or the mechanical `M`, `h`, `B`, with
//! their exact derivatives) runs in the solver, both learners, the
//! simulated plant and on the board.
//!
//! A [`Tape`] is plain data: a list of [`Instruction`]s over a fixed set of
//! registers, a constant pool, and the number of inputs (loaded into the
//! first registers) and outputs (written by [`Op::Store`]). The
//! instructions are split into *sections*, each a contiguous range; a
//! model's tape has a task section (bounds and boundary states from the
//! parameters) and three nested dynamics levels (values; with the state
//! derivatives; with the parameter derivatives), so that evaluating a level
//! runs only the instructions it needs. The host compiles tapes (the
//! `mintime-modelfile` crate, by symbolic differentiation with common
//! subexpressions shared); the core only checks and evaluates them, in `f64`
//! or `f32`, with no heap.

use heapless::Vec;

use crate::limits::{MAX_CONSTANTS, MAX_INSTRUCTIONS, MAX_OUTPUTS, MAX_REGISTERS, MAX_SECTIONS};
use crate::{Error, Real};

/// What an instruction computes. Binary operations read registers `a` and
/// `b`, unary ones `a`; the result goes to register `dst`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[repr(u8)]
pub enum Op {
    /// `dst = constants[a]`.
    Const,
    /// `dst = a + b`.
    Add,
    /// `dst = a − b`.
    Sub,
    /// `dst = a · b`.
    Mul,
    /// `dst = a / b`.
    Div,
    /// `dst = −a`.
    Neg,
    /// `dst = a^n`, the integer `n = b as i16` (repeated multiplication).
    PowI,
    /// `dst = a^b` for `a > 0` (`exp(b ln a)`).
    Pow,
    /// `dst = sin a`.
    Sin,
    /// `dst = cos a`.
    Cos,
    /// `dst = tan a`.
    Tan,
    /// `dst = asin a`.
    Asin,
    /// `dst = acos a`.
    Acos,
    /// `dst = atan a`.
    Atan,
    /// `dst = atan2(a, b)`.
    Atan2,
    /// `dst = sinh a`.
    Sinh,
    /// `dst = cosh a`.
    Cosh,
    /// `dst = tanh a`.
    Tanh,
    /// `dst = exp a`.
    Exp,
    /// `dst = ln a`.
    Log,
    /// `dst = √a`.
    Sqrt,
    /// `outputs[dst] = a` (`dst` an output index, not a register).
    Store,
}

/// One instruction.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Instruction {
    /// The operation.
    pub op: Op,
    /// The result's register (for [`Op::Store`], the output index).
    pub dst: u16,
    /// The first operand's register (for [`Op::Const`], the constant's index).
    pub a: u16,
    /// The second operand's register (for [`Op::PowI`], the exponent).
    pub b: u16,
}

impl Instruction {
    /// An instruction.
    pub const fn new(op: Op, dst: u16, a: u16, b: u16) -> Self {
        Self { op, dst, a, b }
    }
}

/// A checked program: build it with [`Tape::new`], which refuses every
/// index out of range, so that evaluation cannot go wrong.
///
/// `I` is its capacity of instructions: core's [`MAX_INSTRUCTIONS`] by
/// default; a smaller store (a board's, whose RAM holds one model) takes
/// the same serialised tapes up to its own capacity.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Tape<const I: usize = MAX_INSTRUCTIONS> {
    instructions: Vec<Instruction, I>,
    constants: Vec<f64, MAX_CONSTANTS>,
    /// End (exclusive) of each section; section `k` starts where `k − 1`
    /// ends.
    sections: Vec<u16, MAX_SECTIONS>,
    inputs: u16,
    registers: u16,
    outputs: u16,
}

fn capacity(what: &'static str, capacity: usize) -> Error {
    Error::Capacity { what, capacity }
}

fn invalid(reason: &'static str) -> Error {
    Error::InvalidSettings { reason }
}

impl Tape {
    /// Checks and builds a tape: every register below `registers`, every
    /// input register written before it is read (inputs are registers
    /// `0..inputs`), every constant finite and in the pool, every output
    /// index below `outputs`, the sections increasing and covering the
    /// instructions.
    pub fn new(
        instructions: &[Instruction],
        constants: &[f64],
        sections: &[u16],
        inputs: u16,
        registers: u16,
        outputs: u16,
    ) -> Result<Self, Error> {
        Self::build(
            instructions,
            constants,
            sections,
            inputs,
            registers,
            outputs,
        )
    }
}

impl<const I: usize> Tape<I> {
    /// [`Tape::new`] at capacity `I`.
    fn build(
        instructions: &[Instruction],
        constants: &[f64],
        sections: &[u16],
        inputs: u16,
        registers: u16,
        outputs: u16,
    ) -> Result<Self, Error> {
        if instructions.len() > I {
            return Err(capacity("tape instructions", I));
        }
        if constants.len() > MAX_CONSTANTS {
            return Err(capacity("tape constants", MAX_CONSTANTS));
        }
        if sections.len() > MAX_SECTIONS {
            return Err(capacity("tape sections", MAX_SECTIONS));
        }
        if usize::from(registers) > MAX_REGISTERS {
            return Err(capacity("tape registers", MAX_REGISTERS));
        }
        if usize::from(outputs) > MAX_OUTPUTS {
            return Err(capacity("tape outputs", MAX_OUTPUTS));
        }
        if inputs > registers {
            return Err(invalid("tape: more inputs than registers"));
        }
        if constants.iter().any(|c| !c.is_finite()) {
            return Err(Error::NonFinite {
                what: "tape constants",
            });
        }
        let mut previous = 0;
        for &end in sections {
            if end < previous || usize::from(end) > instructions.len() {
                return Err(invalid("tape: sections must increase within the program"));
            }
            previous = end;
        }
        if usize::from(previous) != instructions.len() {
            return Err(invalid("tape: the sections must cover the program"));
        }
        for i in instructions {
            // Results never overwrite an input: a workspace keeps its loaded
            // parameters across runs.
            if i.op != Op::Store && i.dst < inputs {
                return Err(invalid("tape: an instruction writes an input register"));
            }
            let reg = |r: u16| r < registers;
            let ok = match i.op {
                Op::Const => reg(i.dst) && usize::from(i.a) < constants.len(),
                Op::Store => i.dst < outputs && reg(i.a),
                Op::PowI => reg(i.dst) && reg(i.a) && (i.b as i16).unsigned_abs() <= 64,
                Op::Add | Op::Sub | Op::Mul | Op::Div | Op::Pow | Op::Atan2 => {
                    reg(i.dst) && reg(i.a) && reg(i.b)
                }
                _ => reg(i.dst) && reg(i.a),
            };
            if !ok {
                return Err(invalid("tape: an instruction's index is out of range"));
            }
        }
        let copy = |what, cap| capacity(what, cap);
        Ok(Self {
            instructions: Vec::from_slice(instructions)
                .map_err(|_| copy("tape instructions", I))?,
            constants: Vec::from_slice(constants)
                .map_err(|_| copy("tape constants", MAX_CONSTANTS))?,
            sections: Vec::from_slice(sections).map_err(|_| copy("tape sections", MAX_SECTIONS))?,
            inputs,
            registers,
            outputs,
        })
    }

    /// Re-checks a tape that arrived as data (deserialised: a file, an FMU
    /// resource, a frame).
    pub fn checked(self) -> Result<Self, Error> {
        Self::build(
            &self.instructions,
            &self.constants,
            &self.sections,
            self.inputs,
            self.registers,
            self.outputs,
        )
    }

    /// Number of inputs.
    pub fn inputs(&self) -> usize {
        usize::from(self.inputs)
    }

    /// Number of outputs.
    pub fn outputs(&self) -> usize {
        usize::from(self.outputs)
    }

    /// Number of sections.
    pub fn sections(&self) -> usize {
        self.sections.len()
    }

    /// Where each section ends (exclusive), in instructions.
    pub fn section_ends(&self) -> &[u16] {
        &self.sections
    }

    /// Number of instructions.
    pub fn len(&self) -> usize {
        self.instructions.len()
    }

    /// Whether the program is empty.
    pub fn is_empty(&self) -> bool {
        self.instructions.is_empty()
    }

    /// The instructions.
    pub fn instructions(&self) -> &[Instruction] {
        &self.instructions
    }

    /// The constant pool.
    pub fn constants(&self) -> &[f64] {
        &self.constants
    }

    /// Loads `values` into the input registers `first..first + len` of
    /// `ws` (the rest keep theirs: a model loads its parameters once and
    /// its state at every evaluation).
    pub fn load<T: Real>(
        &self,
        ws: &mut Workspace<T>,
        first: usize,
        values: &[T],
    ) -> Result<(), Error> {
        let end = first + values.len();
        if end > self.inputs() {
            return Err(invalid("tape: more values than inputs"));
        }
        ws.registers[first..end].copy_from_slice(values);
        Ok(())
    }

    /// The instructions of sections `first..=last`.
    fn span(&self, first: usize, last: usize) -> Result<(usize, usize), Error> {
        if first > last || last >= self.sections.len() {
            return Err(invalid("tape: no such section"));
        }
        let start = if first == 0 {
            0
        } else {
            usize::from(self.sections[first - 1])
        };
        Ok((start, usize::from(self.sections[last])))
    }

    /// Runs sections `first..=last` on the inputs loaded into `ws`, writing
    /// the outputs their stores reach into `ws`'s outputs (the others keep
    /// their values). Every register an instruction reads was written
    /// before by the same run or is an input (as [`Tape::new`] checks), so
    /// the workspace needs no clearing between runs. A non-finite result of
    /// a store is [`Error::NonFinite`] naming `what` (found at the end of
    /// the run: its outputs are then not to be used).
    pub fn run<T: Real>(
        &self,
        (first, last): (usize, usize),
        ws: &mut Workspace<T>,
        what: &'static str,
    ) -> Result<(), Error> {
        let (start, end) = self.span(first, last)?;
        // Indices are below the capacities (checked in `new`); the masks
        // only let the compiler drop the bounds checks.
        let r = |k: u16| usize::from(k) & (MAX_REGISTERS - 1);
        let reg = &mut ws.registers;
        // sin and cos of one argument come from one `sincos` (the models'
        // own trigonometry, `Real::sincos`); the pairs of the last few
        // arguments are kept, keyed by their bits (sin −0 is −0): a
        // mechanical model's derivatives take the cosines of the angles
        // whose sines its values took, many instructions later.
        let trig = &mut ws.trig;
        trig.clear();
        // A store's non-finite value is reported after the loop, found as
        // the target checks it faster (`Real::FINITE_BY_BRANCH`): `a − a`
        // is zero for a finite `a`, NaN otherwise, and a sum of them stays
        // NaN.
        let (mut finite, mut poison) = (true, T::zero());
        for i in &self.instructions[start..end] {
            let a = reg[r(i.a)];
            let dst = r(i.dst);
            match i.op {
                Op::Add => reg[dst] = a + reg[r(i.b)],
                Op::Sub => reg[dst] = a - reg[r(i.b)],
                Op::Mul => reg[dst] = a * reg[r(i.b)],
                Op::Div => reg[dst] = a / reg[r(i.b)],
                Op::Neg => reg[dst] = -a,
                Op::Const => reg[dst] = T::c(self.constants[usize::from(i.a)]),
                Op::PowI => reg[dst] = powi(a, i.b as i16),
                Op::Store => {
                    if T::FINITE_BY_BRANCH {
                        if !a.is_finite() {
                            finite = false;
                        }
                    } else {
                        #[allow(clippy::eq_op)] // zero but for a non-finite `a`
                        let zero_if_finite = a - a;
                        poison += zero_if_finite;
                    }
                    ws.outputs[usize::from(i.dst) & (OUTPUT_SLOTS - 1)] = a;
                }
                Op::Sin => reg[dst] = trig.sincos(a).0,
                Op::Cos => reg[dst] = trig.sincos(a).1,
                Op::Pow | Op::Atan2 => reg[dst] = T::elementary(i.op, a, reg[r(i.b)]),
                op => reg[dst] = T::elementary(op, a, a),
            }
        }
        if !finite || poison != T::zero() {
            return Err(Error::NonFinite { what });
        }
        Ok(())
    }

    /// [`Tape::run`] at `L` points at once: each instruction is applied to
    /// every lane of `ws` before the next is decoded. The lanes' operations
    /// are the scalar run's, one by one, so each lane's outputs are the
    /// bits a run at its point gives; what is shared is the decoding and
    /// the dispatch, and the lanes' independent chains keep the processor
    /// busy where one point's chain of dependent instructions would make
    /// it wait on every load of the register a store has just written.
    pub fn run_lanes<T: Real, const L: usize>(
        &self,
        (first, last): (usize, usize),
        ws: &mut Lanes<T, L>,
        what: &'static str,
    ) -> Result<(), Error> {
        let (start, end) = self.span(first, last)?;
        let r = |k: u16| usize::from(k) & (MAX_REGISTERS - 1);
        let reg = &mut ws.registers;
        let trig = &mut ws.trig;
        trig.iter_mut().for_each(Trig::clear);
        let mut finite = true;
        for i in &self.instructions[start..end] {
            let a = reg[r(i.a)];
            let b = reg[r(i.b)];
            let dst = r(i.dst);
            match i.op {
                Op::Add => reg[dst] = each(a, b, |a, b| a + b),
                Op::Sub => reg[dst] = each(a, b, |a, b| a - b),
                Op::Mul => reg[dst] = each(a, b, |a, b| a * b),
                Op::Div => reg[dst] = each(a, b, |a, b| a / b),
                Op::Neg => reg[dst] = each(a, b, |a, _| -a),
                Op::Const => reg[dst] = [T::c(self.constants[usize::from(i.a)]); L],
                Op::PowI => reg[dst] = each(a, b, |a, _| powi(a, i.b as i16)),
                Op::Store => {
                    finite &= a.iter().all(|v| v.is_finite());
                    let k = usize::from(i.dst) & (OUTPUT_SLOTS - 1);
                    for (out, v) in ws.outputs.iter_mut().zip(a) {
                        out[k] = v;
                    }
                }
                Op::Sin => reg[dst] = core::array::from_fn(|l| trig[l].sincos(a[l]).0),
                Op::Cos => reg[dst] = core::array::from_fn(|l| trig[l].sincos(a[l]).1),
                op => reg[dst] = each(a, b, |a, b| T::elementary(op, a, b)),
            }
        }
        if !finite {
            return Err(Error::NonFinite { what });
        }
        Ok(())
    }
}

/// Arguments whose `(sin, cos)` a run keeps: enough for the angles of a
/// two- or three-link model and their sums.
const TRIG_SLOTS: usize = 4;

/// The `(sin, cos)` pairs of the last [`TRIG_SLOTS`] arguments of a run
/// (kept in the workspace and cleared per run: a board's plant evaluates
/// its tape many times per tick, and building the slots anew each time
/// cost more than a model without trigonometry evaluates).
#[derive(Clone, Debug)]
struct Trig<T> {
    keys: [u64; TRIG_SLOTS],
    pairs: [(T, T); TRIG_SLOTS],
    /// Slots filled (the first `filled`), and the next one to replace.
    filled: usize,
    next: usize,
}

impl<T: Real> Trig<T> {
    fn new() -> Self {
        Self {
            keys: [0; TRIG_SLOTS],
            pairs: [(T::zero(), T::zero()); TRIG_SLOTS],
            filled: 0,
            next: 0,
        }
    }

    /// Forgets every kept pair.
    fn clear(&mut self) {
        self.filled = 0;
        self.next = 0;
    }

    #[inline(always)]
    fn sincos(&mut self, a: T) -> (T, T) {
        let key = a.to_f64().to_bits();
        for k in 0..self.filled.min(TRIG_SLOTS) {
            if self.keys[k] == key {
                return self.pairs[k];
            }
        }
        self.miss(a, key)
    }

    #[inline(never)]
    fn miss(&mut self, a: T, key: u64) -> (T, T) {
        let pair = a.sincos();
        self.keys[self.next] = key;
        self.pairs[self.next] = pair;
        self.filled = (self.filled + 1).min(TRIG_SLOTS);
        self.next = (self.next + 1) % TRIG_SLOTS;
        pair
    }
}

/// Slots of a workspace's outputs: [`MAX_OUTPUTS`] rounded up to a power
/// of two.
const OUTPUT_SLOTS: usize = MAX_OUTPUTS.next_power_of_two();
const _: () = assert!(MAX_REGISTERS.is_power_of_two());

/// The registers and outputs a tape runs in: made once (zeroed) and kept
/// by whoever evaluates the tape often.
#[derive(Clone, Debug)]
pub struct Workspace<T> {
    registers: [T; MAX_REGISTERS],
    outputs: [T; OUTPUT_SLOTS],
    trig: Trig<T>,
}

impl<T: Real> Workspace<T> {
    /// A zeroed workspace.
    pub fn new() -> Self {
        Self {
            registers: [T::zero(); MAX_REGISTERS],
            outputs: [T::zero(); OUTPUT_SLOTS],
            trig: Trig::new(),
        }
    }

    /// The outputs (an output no store reached is zero).
    pub fn outputs(&self) -> &[T] {
        &self.outputs[..MAX_OUTPUTS]
    }
}

impl<T: Real> Default for Workspace<T> {
    fn default() -> Self {
        Self::new()
    }
}

/// `f` lane by lane.
#[inline(always)]
fn each<T: Copy, const L: usize>(a: [T; L], b: [T; L], f: impl Fn(T, T) -> T) -> [T; L] {
    core::array::from_fn(|l| f(a[l], b[l]))
}

/// The registers and outputs of [`Tape::run_lanes`]: those of `L`
/// [`Workspace`]s, the registers lane by lane in each register (what an
/// instruction works on together), the outputs lane after lane (each
/// lane's read as one slice, as a [`Workspace`]'s).
#[derive(Clone, Debug)]
pub struct Lanes<T, const L: usize> {
    registers: [[T; L]; MAX_REGISTERS],
    outputs: [[T; OUTPUT_SLOTS]; L],
    trig: [Trig<T>; L],
}

impl<T: Real, const L: usize> Lanes<T, L> {
    /// Every lane a copy of `ws` (its loaded parameters and outputs).
    pub fn from_workspace(ws: &Workspace<T>) -> Self {
        Self {
            registers: core::array::from_fn(|k| [ws.registers[k]; L]),
            outputs: [ws.outputs; L],
            trig: core::array::from_fn(|_| Trig::new()),
        }
    }

    /// Loads `values` into lane `lane`'s input registers `first..` (as
    /// [`Tape::load`]).
    pub fn load<const I: usize>(
        &mut self,
        tape: &Tape<I>,
        lane: usize,
        first: usize,
        values: &[T],
    ) -> Result<(), Error> {
        let end = first + values.len();
        if end > tape.inputs() || lane >= L {
            return Err(invalid("tape: more values than inputs"));
        }
        for (reg, &v) in self.registers[first..end].iter_mut().zip(values) {
            reg[lane] = v;
        }
        Ok(())
    }

    /// The outputs of lane `lane` (as [`Workspace::outputs`]).
    pub fn outputs(&self, lane: usize) -> &[T] {
        &self.outputs[lane][..MAX_OUTPUTS]
    }
}

/// `x^n` by repeated squaring (exact for the small integer powers that
/// model files use, and the same in `f64` and `f32`).
pub fn powi<T: Real>(x: T, n: i16) -> T {
    let mut base = if n < 0 { T::one() / x } else { x };
    let mut e = n.unsigned_abs();
    let mut acc = T::one();
    while e > 0 {
        if e & 1 == 1 {
            acc *= base;
        }
        base *= base;
        e >>= 1;
    }
    acc
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn evaluates_a_small_program_in_both_precisions() {
        // out0 = sin(x0) * c0 + x1^2, out1 = atan2(x0, x1)
        let program = [
            Instruction::new(Op::Sin, 2, 0, 0),
            Instruction::new(Op::Const, 3, 0, 0),
            Instruction::new(Op::Mul, 2, 2, 3),
            Instruction::new(Op::PowI, 3, 1, 2),
            Instruction::new(Op::Add, 2, 2, 3),
            Instruction::new(Op::Store, 0, 2, 0),
            Instruction::new(Op::Atan2, 2, 0, 1),
            Instruction::new(Op::Store, 1, 2, 0),
        ];
        let tape = Tape::new(&program, &[2.5], &[6, 8], 2, 4, 2).unwrap();
        let mut ws = Workspace::<f64>::new();
        tape.load(&mut ws, 0, &[0.3, -1.5]).unwrap();
        tape.run((0, 1), &mut ws, "test").unwrap();
        let out = ws.outputs();
        assert_eq!(out[0], libm::sincos(0.3).0 * 2.5 + 2.25);
        assert_eq!(out[1], libm::atan2(0.3, -1.5));
        let mut ws32 = Workspace::<f32>::new();
        tape.load(&mut ws32, 0, &[0.3f32, -1.5]).unwrap();
        tape.run((0, 0), &mut ws32, "test").unwrap();
        assert!((f64::from(ws32.outputs()[0]) - out[0]).abs() < 1e-6);
        assert_eq!(ws32.outputs()[1], 0.0, "section 1 was not run");
    }

    #[test]
    fn lanes_give_each_point_the_bits_of_its_own_run() {
        // Every operation, chained so that each reads the one before, on
        // four points in both precisions (sin and cos of the same argument
        // twice: the per-lane cache).
        use Op::*;
        let ops = [
            Add, Sub, Mul, Div, Neg, PowI, Pow, Sin, Cos, Tan, Asin, Acos, Atan, Atan2, Sinh, Cosh,
            Tanh, Exp, Log, Sqrt, Sin, Cos,
        ];
        let mut program = vec![Instruction::new(Const, 2, 0, 0)];
        for (k, &op) in ops.iter().enumerate() {
            let (dst, prev) = (3 + k as u16, 2 + k as u16);
            let i = match op {
                PowI => Instruction::new(op, dst, prev, 3),
                // arguments kept in the functions' domains
                Asin | Acos | Atan | Tanh | Sqrt | Log | Pow => {
                    Instruction::new(op, dst, 1, prev.min(1))
                }
                _ => Instruction::new(op, dst, prev, 0),
            };
            program.push(i);
            program.push(Instruction::new(Store, k as u16, dst, 0));
        }
        let outputs = ops.len() as u16;
        let end = program.len() as u16;
        let tape = Tape::new(&program, &[0.7], &[end], 2, 3 + outputs, outputs).unwrap();
        let points = [[0.3, 0.25], [-1.1, 0.5], [2.0, 0.75], [0.6, 0.125]];
        fn check<T: Real>(tape: &Tape, points: &[[T; 2]; 4]) {
            let mut lanes = Lanes::<T, 4>::from_workspace(&Workspace::new());
            for (l, p) in points.iter().enumerate() {
                lanes.load(tape, l, 0, p).unwrap();
            }
            tape.run_lanes((0, 0), &mut lanes, "test").unwrap();
            for (l, p) in points.iter().enumerate() {
                let mut ws = Workspace::<T>::new();
                tape.load(&mut ws, 0, p).unwrap();
                tape.run((0, 0), &mut ws, "test").unwrap();
                for k in 0..tape.outputs() {
                    let (one, lane) = (ws.outputs()[k], lanes.outputs(l)[k]);
                    assert_eq!(
                        one.to_f64().to_bits(),
                        lane.to_f64().to_bits(),
                        "lane {l}, output {k}"
                    );
                }
            }
        }
        check::<f64>(&tape, &points);
        check::<f32>(&tape, &points.map(|p| p.map(|v| v as f32)));
        // A non-finite store in any lane is an error of the whole run.
        let log = [
            Instruction::new(Log, 1, 0, 0),
            Instruction::new(Store, 0, 1, 0),
        ];
        let tape = Tape::new(&log, &[], &[2], 1, 2, 1).unwrap();
        let mut lanes = Lanes::<f64, 4>::from_workspace(&Workspace::new());
        for (l, v) in [1.0, 2.0, 0.0, 3.0].iter().enumerate() {
            lanes.load(&tape, l, 0, &[*v]).unwrap();
        }
        assert_eq!(
            tape.run_lanes((0, 0), &mut lanes, "log"),
            Err(Error::NonFinite { what: "log" })
        );
    }

    #[test]
    fn refuses_out_of_range_indices_and_non_finite_results() {
        let bad_register = [Instruction::new(Op::Add, 9, 0, 1)];
        assert!(Tape::new(&bad_register, &[], &[1], 2, 4, 1).is_err());
        let bad_constant = [Instruction::new(Op::Const, 2, 3, 0)];
        assert!(Tape::new(&bad_constant, &[1.0], &[1], 2, 4, 1).is_err());
        let writes_input = [Instruction::new(Op::Neg, 1, 0, 0)];
        assert!(Tape::new(&writes_input, &[], &[1], 2, 4, 1).is_err());
        let bad_output = [Instruction::new(Op::Store, 1, 0, 0)];
        assert!(Tape::new(&bad_output, &[], &[1], 2, 4, 1).is_err());
        assert!(Tape::new(&[], &[f64::NAN], &[0], 2, 4, 1).is_err());
        assert!(Tape::new(&bad_output, &[], &[0], 2, 4, 2).is_err());
        let log = [
            Instruction::new(Op::Log, 1, 0, 0),
            Instruction::new(Op::Store, 0, 1, 0),
        ];
        let tape = Tape::new(&log, &[], &[2], 1, 2, 1).unwrap();
        let mut ws = Workspace::new();
        tape.load(&mut ws, 0, &[-1.0]).unwrap();
        assert_eq!(
            tape.run((0, 0), &mut ws, "the drift"),
            Err(Error::NonFinite { what: "the drift" })
        );
        // The same in f32, whose stores are checked by another path
        // (`Real::FINITE_BY_BRANCH`): NaN and an infinity (ln 0).
        for bad in [-1.0f32, 0.0] {
            let mut ws = Workspace::<f32>::new();
            tape.load(&mut ws, 0, &[bad]).unwrap();
            assert_eq!(
                tape.run((0, 0), &mut ws, "the drift"),
                Err(Error::NonFinite { what: "the drift" }),
                "{bad}"
            );
        }
        // A negative integer power reads no register with its exponent.
        let inverse = [
            Instruction::new(Op::PowI, 1, 0, (-2i16) as u16),
            Instruction::new(Op::Store, 0, 1, 0),
        ];
        let tape = Tape::new(&inverse, &[], &[2], 1, 2, 1).unwrap();
        tape.load(&mut ws, 0, &[2.0]).unwrap();
        tape.run((0, 0), &mut ws, "test").unwrap();
        assert_eq!(ws.outputs()[0], 0.25);
    }

    #[test]
    fn kept_sines_and_cosines_are_their_own_arguments() {
        // Five arguments for four slots, each sine taken long before its
        // cosine, and one argument again after it was replaced.
        let mut program = std::vec::Vec::new();
        let args = [
            (Op::Add, 0, 1),
            (Op::Sub, 0, 1),
            (Op::Mul, 0, 1),
            (Op::Div, 0, 1),
        ];
        for (k, &(op, a, b)) in args.iter().enumerate() {
            program.push(Instruction::new(op, 3 + k as u16, a, b));
        }
        let order = [0u16, 3, 4, 1, 5, 6];
        let mut out = 0;
        for &arg in order.iter().chain(order.iter()).chain(&[0, 3]) {
            program.push(Instruction::new(Op::Sin, 7, arg, 0));
            program.push(Instruction::new(Op::Store, out, 7, 0));
            program.push(Instruction::new(Op::Cos, 7, arg, 0));
            program.push(Instruction::new(Op::Store, out + 1, 7, 0));
            out += 2;
        }
        let len = program.len() as u16;
        let tape = Tape::new(&program, &[], &[len], 3, 8, out).unwrap();
        let mut ws = Workspace::<f64>::new();
        let x = [0.7, -1.3, 2.0];
        tape.load(&mut ws, 0, &x).unwrap();
        tape.run((0, 0), &mut ws, "test").unwrap();
        let value = |arg: u16| match arg {
            0..=2 => x[usize::from(arg)],
            3 => x[0] + x[1],
            4 => x[0] - x[1],
            5 => x[0] * x[1],
            _ => x[0] / x[1],
        };
        for (k, &arg) in order.iter().chain(order.iter()).chain(&[0, 3]).enumerate() {
            let (sin, cos) = libm::sincos(value(arg));
            assert_eq!(ws.outputs()[2 * k], sin, "sin of argument {arg}");
            assert_eq!(ws.outputs()[2 * k + 1], cos, "cos of argument {arg}");
        }
        // A NaN argument is no kept argument: its sine is NaN, refused.
        let nan = [
            Instruction::new(Op::Sin, 1, 0, 0),
            Instruction::new(Op::Log, 2, 0, 0),
            Instruction::new(Op::Sin, 1, 2, 0),
            Instruction::new(Op::Store, 0, 1, 0),
        ];
        let tape = Tape::new(&nan, &[], &[4], 1, 3, 1).unwrap();
        tape.load(&mut ws, 0, &[-1.0]).unwrap();
        assert_eq!(
            tape.run((0, 0), &mut ws, "test"),
            Err(Error::NonFinite { what: "test" })
        );
    }

    #[test]
    fn integer_powers_are_exact() {
        assert_eq!(powi(3.0f64, 4), 81.0);
        assert_eq!(powi(2.0f64, -2), 0.25);
        assert_eq!(powi(7.0f64, 0), 1.0);
    }
}
