//! Expressions as a hash-consed graph (every distinct subexpression once),
//! their symbolic derivatives, and the emission of a graph's outputs as a
//! core [`Tape`] with registers reused once a value is dead.
//!
//! Constructors fold constants and drop the identities (`x + 0`, `x · 1`,
//! `x · 0`), so that the derivative blocks of a model, mostly zeros, cost
//! nothing; commutative operands are ordered, so that `a·b` and `b·a` are one
//! node.

use foldhash::{HashMap, HashMapExt, HashSet, HashSetExt};

use mintime_core::limits::{MAX_CONSTANTS, MAX_INSTRUCTIONS, MAX_REGISTERS};
use mintime_core::tape::{Instruction, Op, Tape};

/// A node of the graph.
pub type Id = u32;

/// What a node computes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Node {
    /// A constant (its bits: hashable).
    Const(u64),
    /// Tape input `k` (a state, then the parameters).
    Var(u16),
    /// A unary function.
    Unary(Op, Id),
    /// A binary operation or function.
    Binary(Op, Id, Id),
    /// An integer power.
    PowI(Id, i16),
}

/// Largest integer exponent compiled to repeated multiplication.
const MAX_POWI: f64 = 64.0;

/// The graph.
#[derive(Default)]
pub struct Graph {
    nodes: Vec<Node>,
    index: HashMap<Node, Id>,
    /// Which inputs each node depends on (bit `k` for input `k`).
    depends: Vec<u64>,
    derivatives: HashMap<(Id, u16), Id>,
}

impl Graph {
    fn intern(&mut self, node: Node) -> Id {
        if let Some(&id) = self.index.get(&node) {
            return id;
        }
        let depends = match node {
            Node::Const(_) => 0,
            Node::Var(k) => 1u64 << k,
            Node::Unary(_, a) | Node::PowI(a, _) => self.depends[a as usize],
            Node::Binary(_, a, b) => self.depends[a as usize] | self.depends[b as usize],
        };
        let id = self.nodes.len() as Id;
        self.nodes.push(node);
        self.depends.push(depends);
        self.index.insert(node, id);
        id
    }

    /// The node of `id`.
    pub fn node(&self, id: Id) -> Node {
        self.nodes[id as usize]
    }

    /// The constant's value, if `id` is one.
    pub fn constant(&self, id: Id) -> Option<f64> {
        match self.node(id) {
            Node::Const(bits) => Some(f64::from_bits(bits)),
            _ => None,
        }
    }

    /// Whether `id` depends on input `k`.
    pub fn depends_on(&self, id: Id, k: u16) -> bool {
        self.depends[id as usize] & (1u64 << k) != 0
    }

    /// Whether `id` depends on any of the inputs in `mask`.
    pub fn depends_on_any(&self, id: Id, mask: u64) -> bool {
        self.depends[id as usize] & mask != 0
    }

    /// A constant (`-0.0` is `0.0`).
    pub fn num(&mut self, value: f64) -> Id {
        let value = if value == 0.0 { 0.0 } else { value };
        self.intern(Node::Const(value.to_bits()))
    }

    /// Tape input `k`.
    pub fn var(&mut self, k: u16) -> Id {
        self.intern(Node::Var(k))
    }

    /// `a + b`.
    pub fn add(&mut self, a: Id, b: Id) -> Id {
        match (self.constant(a), self.constant(b)) {
            (Some(x), Some(y)) => self.num(x + y),
            (Some(0.0), _) => b,
            (_, Some(0.0)) => a,
            _ => self.intern(Node::Binary(Op::Add, a.min(b), a.max(b))),
        }
    }

    /// `a − b`.
    pub fn sub(&mut self, a: Id, b: Id) -> Id {
        match (self.constant(a), self.constant(b)) {
            (Some(x), Some(y)) => self.num(x - y),
            (Some(0.0), _) => self.neg(b),
            (_, Some(0.0)) => a,
            _ if a == b => self.num(0.0),
            _ => self.intern(Node::Binary(Op::Sub, a, b)),
        }
    }

    /// `a · b`.
    pub fn mul(&mut self, a: Id, b: Id) -> Id {
        match (self.constant(a), self.constant(b)) {
            (Some(x), Some(y)) => self.num(x * y),
            (Some(0.0), _) | (_, Some(0.0)) => self.num(0.0),
            (Some(1.0), _) => b,
            (_, Some(1.0)) => a,
            (Some(-1.0), _) => self.neg(b),
            (_, Some(-1.0)) => self.neg(a),
            _ => self.intern(Node::Binary(Op::Mul, a.min(b), a.max(b))),
        }
    }

    /// `a / b`.
    pub fn div(&mut self, a: Id, b: Id) -> Id {
        match (self.constant(a), self.constant(b)) {
            (Some(x), Some(y)) if y != 0.0 => self.num(x / y),
            (Some(0.0), _) => self.num(0.0),
            (_, Some(1.0)) => a,
            _ => self.intern(Node::Binary(Op::Div, a, b)),
        }
    }

    /// `−a`.
    pub fn neg(&mut self, a: Id) -> Id {
        if let Some(x) = self.constant(a) {
            return self.num(-x);
        }
        if let Node::Unary(Op::Neg, inner) = self.node(a) {
            return inner;
        }
        self.intern(Node::Unary(Op::Neg, a))
    }

    /// `a^b`: an integer constant exponent is repeated multiplication.
    pub fn pow(&mut self, a: Id, b: Id) -> Id {
        if let Some(e) = self.constant(b) {
            if e == e.trunc() && e.abs() <= MAX_POWI {
                return self.powi(a, e as i16);
            }
            if e == 0.5 {
                return self.unary(Op::Sqrt, a);
            }
        }
        match (self.constant(a), self.constant(b)) {
            (Some(x), Some(y)) => self.num(libm::pow(x, y)),
            _ => self.intern(Node::Binary(Op::Pow, a, b)),
        }
    }

    /// `a^n`.
    pub fn powi(&mut self, a: Id, n: i16) -> Id {
        match n {
            0 => self.num(1.0),
            1 => a,
            _ => match self.constant(a) {
                Some(x) => self.num(mintime_core::tape::powi(x, n)),
                None => self.intern(Node::PowI(a, n)),
            },
        }
    }

    /// A unary function (`Sin` … `Sqrt`, `Neg`).
    pub fn unary(&mut self, op: Op, a: Id) -> Id {
        if op == Op::Neg {
            return self.neg(a);
        }
        if let Some(x) = self.constant(a) {
            let value = <f64 as mintime_core::Real>::elementary(op, x, 0.0);
            if value.is_finite() {
                return self.num(value);
            }
        }
        self.intern(Node::Unary(op, a))
    }

    /// `atan2(a, b)`.
    pub fn atan2(&mut self, a: Id, b: Id) -> Id {
        match (self.constant(a), self.constant(b)) {
            (Some(x), Some(y)) => self.num(libm::atan2(x, y)),
            _ => self.intern(Node::Binary(Op::Atan2, a, b)),
        }
    }

    /// `∂id/∂(input k)`.
    pub fn derivative(&mut self, id: Id, k: u16) -> Id {
        // Operands first, iteratively (a deep graph must not overflow the
        // stack): each node's step then finds its operands' derivatives.
        let mut stack = vec![id];
        while let Some(&top) = stack.last() {
            let pending: Vec<Id> = operands(self.node(top))
                .into_iter()
                .flatten()
                .filter(|&o| self.depends_on(o, k) && !self.derivatives.contains_key(&(o, k)))
                .collect();
            if pending.is_empty() {
                self.derivative_step(top, k);
                stack.pop();
            } else {
                stack.extend(pending);
            }
        }
        self.derivative_step(id, k)
    }

    /// `∂id/∂(input k)`, the operands' derivatives known (or shallow).
    fn derivative_step(&mut self, id: Id, k: u16) -> Id {
        if !self.depends_on(id, k) {
            return self.num(0.0);
        }
        if let Some(&d) = self.derivatives.get(&(id, k)) {
            return d;
        }
        let d = match self.node(id) {
            Node::Const(_) => self.num(0.0),
            Node::Var(j) => self.num(if j == k { 1.0 } else { 0.0 }),
            Node::PowI(a, n) => {
                let da = self.derivative_step(a, k);
                let p = self.powi(a, n - 1);
                let c = self.num(f64::from(n));
                let np = self.mul(c, p);
                self.mul(np, da)
            }
            Node::Unary(op, a) => {
                let da = self.derivative_step(a, k);
                let outer = self.outer_derivative(op, a, id);
                self.mul(outer, da)
            }
            Node::Binary(op, a, b) => {
                let da = self.derivative_step(a, k);
                let db = self.derivative_step(b, k);
                match op {
                    Op::Add => self.add(da, db),
                    Op::Sub => self.sub(da, db),
                    Op::Mul => {
                        let l = self.mul(da, b);
                        let r = self.mul(a, db);
                        self.add(l, r)
                    }
                    Op::Div => {
                        // (a' − (a/b) b') / b
                        let q = self.mul(id, db);
                        let top = self.sub(da, q);
                        self.div(top, b)
                    }
                    Op::Pow if self.constant(b).is_some() => {
                        // c a^(c−1) a' for a constant exponent: finite at
                        // a = 0 when c ≥ 1, where the general rule is 0·∞.
                        let c = self.constant(b).unwrap_or_default();
                        let cm1 = self.num(c - 1.0);
                        let p = self.pow(a, cm1);
                        let cp = self.mul(b, p);
                        self.mul(cp, da)
                    }
                    Op::Pow => {
                        // a^b (b' ln a + b a' / a)
                        let ln = self.unary(Op::Log, a);
                        let l = self.mul(db, ln);
                        let ba = self.mul(b, da);
                        let r = self.div(ba, a);
                        let s = self.add(l, r);
                        self.mul(id, s)
                    }
                    Op::Atan2 => {
                        // (b a' − a b') / (a² + b²)
                        let l = self.mul(b, da);
                        let r = self.mul(a, db);
                        let top = self.sub(l, r);
                        let a2 = self.powi(a, 2);
                        let b2 = self.powi(b, 2);
                        let den = self.add(a2, b2);
                        self.div(top, den)
                    }
                    _ => unreachable!("binary nodes are built by add … atan2"),
                }
            }
        };
        self.derivatives.insert((id, k), d);
        d
    }

    /// `f'(a)` for the unary `f = op` with `id = f(a)`.
    fn outer_derivative(&mut self, op: Op, a: Id, id: Id) -> Id {
        let one = self.num(1.0);
        match op {
            Op::Neg => self.num(-1.0),
            Op::Sin => self.unary(Op::Cos, a),
            Op::Cos => {
                let s = self.unary(Op::Sin, a);
                self.neg(s)
            }
            Op::Tan => {
                let t2 = self.powi(id, 2);
                self.add(one, t2)
            }
            Op::Asin | Op::Acos => {
                let a2 = self.powi(a, 2);
                let d = self.sub(one, a2);
                let r = self.unary(Op::Sqrt, d);
                let inv = self.div(one, r);
                if op == Op::Asin {
                    inv
                } else {
                    self.neg(inv)
                }
            }
            Op::Atan => {
                let a2 = self.powi(a, 2);
                let d = self.add(one, a2);
                self.div(one, d)
            }
            Op::Sinh => self.unary(Op::Cosh, a),
            Op::Cosh => self.unary(Op::Sinh, a),
            Op::Tanh => {
                let t2 = self.powi(id, 2);
                self.sub(one, t2)
            }
            Op::Exp => id,
            Op::Log => self.div(one, a),
            Op::Sqrt => {
                let two = self.num(2.0);
                let d = self.mul(two, id);
                self.div(one, d)
            }
            _ => unreachable!("unary nodes are built by unary and neg"),
        }
    }

    /// How many nodes the graph holds.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Whether the graph is empty.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// How many nodes other than inputs `roots` reach: what a tape computes
    /// for them.
    pub fn reached(&self, roots: &[Id]) -> usize {
        let mut seen = HashSet::new();
        let mut stack = roots.to_vec();
        while let Some(id) = stack.pop() {
            if seen.insert(id) {
                stack.extend(operands(self.node(id)).into_iter().flatten());
            }
        }
        seen.iter()
            .filter(|&&id| !matches!(self.node(id), Node::Var(_)))
            .count()
    }

    /// Evaluates `id` at `inputs` (for checks at the nominal point).
    pub fn value(&self, id: Id, inputs: &[f64]) -> f64 {
        let mut memo: HashMap<Id, f64> = HashMap::new();
        self.value_memo(id, inputs, &mut memo)
    }

    fn value_memo(&self, id: Id, inputs: &[f64], memo: &mut HashMap<Id, f64>) -> f64 {
        if let Some(&v) = memo.get(&id) {
            return v;
        }
        // Operands first, iteratively: a deep graph must not overflow the
        // stack.
        let mut stack = vec![id];
        while let Some(&top) = stack.last() {
            if memo.contains_key(&top) {
                stack.pop();
                continue;
            }
            let pending: Vec<Id> = operands(self.node(top))
                .into_iter()
                .flatten()
                .filter(|o| !memo.contains_key(o))
                .collect();
            if !pending.is_empty() {
                stack.extend(pending);
                continue;
            }
            let get = |o: Id| memo[&o];
            let v = match self.node(top) {
                Node::Const(bits) => f64::from_bits(bits),
                Node::Var(k) => inputs[usize::from(k)],
                Node::PowI(a, n) => mintime_core::tape::powi(get(a), n),
                Node::Unary(Op::Neg, a) => -get(a),
                Node::Unary(op, a) => <f64 as mintime_core::Real>::elementary(op, get(a), 0.0),
                Node::Binary(op, a, b) => {
                    let (x, y) = (get(a), get(b));
                    match op {
                        Op::Add => x + y,
                        Op::Sub => x - y,
                        Op::Mul => x * y,
                        Op::Div => x / y,
                        _ => <f64 as mintime_core::Real>::elementary(op, x, y),
                    }
                }
            };
            memo.insert(top, v);
            stack.pop();
        }
        memo[&id]
    }
}

fn operands(node: Node) -> [Option<Id>; 2] {
    match node {
        Node::Const(_) | Node::Var(_) => [None, None],
        Node::Unary(_, a) | Node::PowI(a, _) => [Some(a), None],
        Node::Binary(_, a, b) => [Some(a), Some(b)],
    }
}

/// Why a graph does not fit a tape.
#[derive(Debug, Clone, PartialEq)]
pub struct TooLarge {
    /// Which capacity.
    pub what: &'static str,
    /// Its limit.
    pub limit: usize,
}

/// Emits `sections` (each a list of `(output index, node)`) as one tape
/// with `inputs` inputs and `outputs` outputs. Section 0 stands alone (it
/// is run by itself). The later ones are the levels of one program, each
/// run after the ones before it; what in them does not depend on the
/// `varying` inputs (bit `k` for input `k`: the state) is hoisted into a
/// section of its own, emitted after section 0, whose values stay in
/// their registers: it runs when the other inputs (the parameters) are
/// loaded, not at every evaluation. The tape has one section more than
/// `sections`.
pub fn emit(
    graph: &Graph,
    inputs: u16,
    outputs: u16,
    sections: &[Vec<(u16, Id)>],
    varying: u64,
) -> Result<Tape, TooLarge> {
    // 1. The order: each output's operands depth-first, then its store;
    // invariant nodes and stores go to the hoisted section.
    enum Step {
        Compute(Id),
        Store(u16, Id),
    }
    let is_var = |id: Id| matches!(graph.node(id), Node::Var(_));
    let mut task: Vec<Step> = Vec::new();
    let mut hoisted: Vec<Step> = Vec::new();
    let mut levels: Vec<Vec<Step>> = Vec::new();
    let mut done: HashMap<Id, ()> = HashMap::new();
    for (s, section) in sections.iter().enumerate() {
        if s == 1 {
            done.clear();
        }
        let mut level = Vec::new();
        for &(out, id) in section {
            let mut stack = vec![id];
            while let Some(&top) = stack.last() {
                if done.contains_key(&top) || is_var(top) {
                    stack.pop();
                    continue;
                }
                let pending: Vec<Id> = operands(graph.node(top))
                    .into_iter()
                    .flatten()
                    .filter(|o| !done.contains_key(o) && !is_var(*o))
                    .collect();
                if pending.is_empty() {
                    let step = Step::Compute(top);
                    match s {
                        0 => task.push(step),
                        _ if !graph.depends_on_any(top, varying) => hoisted.push(step),
                        _ => level.push(step),
                    }
                    done.insert(top, ());
                    stack.pop();
                } else {
                    stack.extend(pending);
                }
            }
            let store = Step::Store(out, id);
            match s {
                0 => task.push(store),
                _ if !graph.depends_on_any(id, varying) => hoisted.push(store),
                _ => level.push(store),
            }
        }
        if s > 0 {
            levels.push(level);
        }
    }
    let mut ends = vec![task.len(), task.len() + hoisted.len()];
    let mut steps = task;
    steps.extend(hoisted);
    for level in levels {
        steps.extend(level);
        ends.push(steps.len());
    }
    if steps.len() > MAX_INSTRUCTIONS {
        return Err(TooLarge {
            what: "tape instructions",
            limit: MAX_INSTRUCTIONS,
        });
    }
    // 2. Last uses, per section group (section 0 apart from the rest).
    let group = |i: usize| usize::from(i >= ends[0]);
    let mut last_use: HashMap<(usize, Id), usize> = HashMap::new();
    for (i, step) in steps.iter().enumerate() {
        let used: Vec<Id> = match step {
            Step::Compute(id) => operands(graph.node(*id)).into_iter().flatten().collect(),
            Step::Store(_, id) => vec![*id],
        };
        for u in used {
            last_use.insert((group(i), u), i);
        }
    }
    // The constant pool first: hoisted constants hold registers for good,
    // so a pool too large would otherwise show as a lack of registers.
    let distinct: HashSet<u64> = steps
        .iter()
        .filter_map(|step| match step {
            Step::Compute(id) => match graph.node(*id) {
                Node::Const(bits) => Some(bits),
                _ => None,
            },
            Step::Store(..) => None,
        })
        .collect();
    if distinct.len() > MAX_CONSTANTS {
        return Err(TooLarge {
            what: "tape constants",
            limit: MAX_CONSTANTS,
        });
    }
    // Hoisted values the levels read keep their registers.
    let pinned: HashSet<Id> = steps[ends[0]..ends[1]]
        .iter()
        .filter_map(|step| match step {
            Step::Compute(id) if last_use.get(&(1, *id)).is_some_and(|&u| u >= ends[1]) => {
                Some(*id)
            }
            _ => None,
        })
        .collect();
    // 3. Registers: inputs fixed at 0..inputs, the rest from a free list.
    let mut constants: Vec<f64> = Vec::new();
    let mut constant_index: HashMap<u64, u16> = HashMap::new();
    let mut register: HashMap<Id, u16> = HashMap::new();
    let mut free: Vec<u16> = Vec::new();
    let mut next = inputs;
    let mut code: Vec<Instruction> = Vec::with_capacity(steps.len());
    let reg_of = |register: &HashMap<Id, u16>, id: Id| match graph.node(id) {
        Node::Var(k) => k,
        _ => register[&id],
    };
    for (i, step) in steps.iter().enumerate() {
        if i == ends[0] {
            register.clear();
            free.clear();
            next = inputs;
        }
        let g = group(i);
        match *step {
            Step::Store(out, id) => {
                code.push(Instruction::new(Op::Store, out, reg_of(&register, id), 0));
                release(
                    &mut free,
                    &register,
                    &last_use,
                    (g, i, &pinned),
                    &[id],
                    graph,
                );
            }
            Step::Compute(id) => {
                let node = graph.node(id);
                let ops: Vec<Id> = operands(node).into_iter().flatten().collect();
                let regs: Vec<u16> = ops.iter().map(|&o| reg_of(&register, o)).collect();
                // Operands whose last use this is free their registers
                // first, so that the result may take one of them.
                release(
                    &mut free,
                    &register,
                    &last_use,
                    (g, i, &pinned),
                    &ops,
                    graph,
                );
                let dst = match free.pop() {
                    Some(r) => r,
                    None => {
                        if usize::from(next) >= MAX_REGISTERS {
                            return Err(TooLarge {
                                what: "tape registers",
                                limit: MAX_REGISTERS,
                            });
                        }
                        next += 1;
                        next - 1
                    }
                };
                register.insert(id, dst);
                let instruction = match node {
                    Node::Const(bits) => {
                        let k = match constant_index.get(&bits) {
                            Some(&k) => k,
                            None => {
                                if constants.len() >= MAX_CONSTANTS {
                                    return Err(TooLarge {
                                        what: "tape constants",
                                        limit: MAX_CONSTANTS,
                                    });
                                }
                                constants.push(f64::from_bits(bits));
                                let k = (constants.len() - 1) as u16;
                                constant_index.insert(bits, k);
                                k
                            }
                        };
                        Instruction::new(Op::Const, dst, k, 0)
                    }
                    Node::Var(_) => unreachable!("inputs are never computed"),
                    Node::PowI(_, n) => Instruction::new(Op::PowI, dst, regs[0], n as u16),
                    Node::Unary(op, _) => Instruction::new(op, dst, regs[0], 0),
                    Node::Binary(op, _, _) => Instruction::new(op, dst, regs[0], regs[1]),
                };
                code.push(instruction);
                // A value nobody reads (it cannot happen for a stored one)
                // would hold its register for ever.
                if !last_use.contains_key(&(g, id)) {
                    free.push(dst);
                }
            }
        }
    }
    let registers = next.max(inputs).max(
        code.iter()
            .filter(|c| c.op != Op::Store)
            .map(|c| c.dst + 1)
            .max()
            .unwrap_or(0),
    );
    let sections: Vec<u16> = ends.iter().map(|&e| e as u16).collect();
    Tape::new(&code, &constants, &sections, inputs, registers, outputs).map_err(|_| TooLarge {
        what: "tape",
        limit: MAX_INSTRUCTIONS,
    })
}

/// Frees the registers of `ids` whose last use (in `group`) is `at`; a
/// hoisted value keeps its register once the levels read it.
fn release(
    free: &mut Vec<u16>,
    register: &HashMap<Id, u16>,
    last_use: &HashMap<(usize, Id), usize>,
    (group, at, pinned): (usize, usize, &HashSet<Id>),
    ids: &[Id],
    graph: &Graph,
) {
    for (n, &id) in ids.iter().enumerate() {
        if ids[..n].contains(&id) || matches!(graph.node(id), Node::Var(_)) || pinned.contains(&id)
        {
            continue;
        }
        if last_use.get(&(group, id)) == Some(&at) {
            free.push(register[&id]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivatives_match_central_differences_through_the_tape() {
        // y = sin(x0) * x1^3 / (1 + x0^2) + atan2(x1, x0) + exp(x0 * x1)
        let mut g = Graph::default();
        let (x0, x1) = (g.var(0), g.var(1));
        let s = g.unary(Op::Sin, x0);
        let c3 = g.powi(x1, 3);
        let num = g.mul(s, c3);
        let one = g.num(1.0);
        let x02 = g.powi(x0, 2);
        let den = g.add(one, x02);
        let q = g.div(num, den);
        let at = g.atan2(x1, x0);
        let p = g.mul(x0, x1);
        let e = g.unary(Op::Exp, p);
        let y0 = g.add(q, at);
        let y = g.add(y0, e);
        let d0 = g.derivative(y, 0);
        let d1 = g.derivative(y, 1);
        let tape = emit(
            &g,
            2,
            3,
            &[vec![], vec![(0, y)], vec![(1, d0), (2, d1)], vec![]],
            0b11,
        )
        .unwrap();
        let at_point = |x: [f64; 2]| {
            let mut ws = mintime_core::tape::Workspace::new();
            tape.load(&mut ws, 0, &x).unwrap();
            tape.run((1, 3), &mut ws, "test").unwrap();
            [ws.outputs()[0], ws.outputs()[1], ws.outputs()[2]]
        };
        let x = [0.7, -1.3];
        let out = at_point(x);
        assert_eq!(out[0], g.value(y, &x));
        for (k, &d) in [out[1], out[2]].iter().enumerate() {
            let h = 1e-6;
            let mut xp = x;
            let mut xm = x;
            xp[k] += h;
            xm[k] -= h;
            let fd = (at_point(xp)[0] - at_point(xm)[0]) / (2.0 * h);
            assert!(
                (fd - d).abs() < 1e-8 * d.abs().max(1.0),
                "∂y/∂x{k}: {d} vs {fd}"
            );
        }
    }

    #[test]
    fn shared_subexpressions_are_one_node_and_registers_are_reused() {
        let mut g = Graph::default();
        let x = g.var(0);
        let a = g.unary(Op::Sin, x);
        let b = g.unary(Op::Sin, x);
        assert_eq!(a, b);
        let y = g.var(1);
        assert_eq!(g.mul(x, y), g.mul(y, x));
        // a long chain needs only a couple of registers
        let mut acc = x;
        for _ in 0..500 {
            let s = g.unary(Op::Sin, acc);
            acc = g.add(s, y);
        }
        let tape = emit(&g, 2, 1, &[vec![], vec![(0, acc)], vec![], vec![]], 0b11).unwrap();
        assert!(tape.len() > 1000);
        let mut ws = mintime_core::tape::Workspace::new();
        tape.load(&mut ws, 0, &[0.1, 0.2]).unwrap();
        tape.run((1, 2), &mut ws, "test").unwrap();
        assert_eq!(ws.outputs()[0], g.value(acc, &[0.1, 0.2]));
    }
}
