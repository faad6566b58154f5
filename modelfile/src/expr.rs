//! The expression grammar and its translation into the graph.
//!
//! ```text
//! sum     = product (("+" | "-") product)*
//! product = unary (("*" | "/") unary)*
//! unary   = ("-" | "+")* power
//! power   = atom ("^" unary)?            right-associative, binds tighter than unary minus
//! atom    = number | call | name | "(" sum ")"
//! call    = name "(" sum ("," sum)* ")"
//! number  = (digit+ ("." digit*)? | "." digit+) (("e" | "E") ("+" | "-")? digit+)?
//! name    = (letter | "_") (letter | digit | "_")*     ASCII; blanks between the others
//! ```
//!
//! Two passes, so that a syntax error is reported before any name is
//! resolved (a name may pull in a definition, and its errors): a
//! recursive-descent parser checks the whole text and writes it in postfix
//! order (`Step`), then the steps are added to the graph from a stack, in
//! the order a recursive translation would add them. A hand-written parser,
//! not a generated one: a 4 KB expression parses in microseconds, and a
//! file of sixty of them loads well inside its budget (`tests/bad_files.rs`).
//!
//! Names are resolved by the caller ([`Scope`]); functions are the smooth
//! ones the solver can differentiate.

use mintime_core::tape::Op;

use crate::graph::{Graph, Id};

/// Longest expression accepted (bytes).
pub const MAX_EXPRESSION: usize = 4096;
/// Deepest nesting of parentheses, calls and powers accepted ([`nesting`]);
/// also of the definitions an expression uses, through theirs, each one
/// level with its own nesting (`Names` in the crate root).
pub const MAX_NESTING: usize = 64;

/// An error inside an expression: the byte offset in the expression, and
/// the message.
#[derive(Debug, Clone, PartialEq)]
pub struct ExprError {
    /// Byte offset in the expression text.
    pub offset: usize,
    /// What is wrong and what was expected.
    pub message: String,
}

impl ExprError {
    fn at(offset: usize, message: impl Into<String>) -> Self {
        Self {
            offset,
            message: message.into(),
        }
    }
}

/// Resolves names while an expression is translated.
pub trait Scope {
    /// The node of `name`, or an error message (unknown name, with the
    /// closest defined one; a name not allowed here).
    fn resolve(&mut self, graph: &mut Graph, name: &str) -> Result<Id, String>;
}

/// Parses `text` and adds it to `graph`.
pub fn translate(text: &str, graph: &mut Graph, scope: &mut dyn Scope) -> Result<Id, ExprError> {
    if text.len() > MAX_EXPRESSION {
        return Err(ExprError::at(
            0,
            format!(
                "the expression is {} bytes long; at most {MAX_EXPRESSION} are accepted",
                text.len()
            ),
        ));
    }
    // Before pest: its recursion (and the translation's) follows the
    // nesting.
    if let Err(i) = nesting(text, MAX_NESTING) {
        return Err(ExprError::at(
            i,
            format!("parentheses, calls and powers nested deeper than {MAX_NESTING}"),
        ));
    }
    let mut parser = Parser {
        text,
        at: 0,
        steps: Vec::new(),
    };
    parser.sum()?;
    parser.expect_end(None, "an operator or the end of the expression")?;
    add_steps(text, &parser.steps, graph, scope)
}

/// The deepest nesting of `text`: open parentheses (and calls) and the
/// links of power chains (`a^b^c` nests to the right: each `^` is a level
/// until the chain ends); `Err(offset)` where it first exceeds `limit`.
pub fn nesting(text: &str, limit: usize) -> Result<usize, usize> {
    let b = text.as_bytes();
    // Per open parenthesis (the whole text first), its chain's links.
    let mut links = vec![0usize];
    let (mut depth, mut deepest, mut operand, mut i) = (0usize, 0usize, false, 0);
    while i < b.len() {
        let c = b[i];
        if c.is_ascii_digit() || c == b'.' {
            // A number, its exponent's sign included.
            while i < b.len() && (b[i].is_ascii_digit() || b[i] == b'.') {
                i += 1;
            }
            if i + 1 < b.len() && b[i] | 0x20 == b'e' && matches!(b[i + 1], b'+' | b'-') {
                i += 2;
            }
            operand = true;
            continue;
        }
        if c.is_ascii_alphabetic() || c == b'_' {
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_') {
                i += 1;
            }
            operand = true;
            continue;
        }
        let top = links.len() - 1;
        match c {
            b'(' => {
                depth += 1;
                links.push(0);
                operand = false;
            }
            b')' if top > 0 => {
                depth -= 1 + links.pop().unwrap_or(0);
                operand = true;
            }
            b'^' => {
                links[top] += 1;
                depth += 1;
                operand = false;
            }
            // A sign, not an operator: the chain goes on.
            b'+' | b'-' if !operand => {}
            b'+' | b'-' | b'*' | b'/' | b',' => {
                depth -= links[top];
                links[top] = 0;
                operand = false;
            }
            _ => {}
        }
        if depth > limit {
            return Err(i);
        }
        deepest = deepest.max(depth);
        i += 1;
    }
    Ok(deepest)
}

/// One step of an expression in postfix order: its operands are the
/// steps before it. Text as byte ranges of the expression.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Step {
    Number {
        start: usize,
        end: usize,
    },
    Name {
        start: usize,
        end: usize,
    },
    Negate,
    Add,
    Subtract,
    Multiply,
    Divide,
    Power,
    /// A call of the function named `start..end`, on the last `arguments`
    /// values.
    Call {
        start: usize,
        end: usize,
        arguments: usize,
    },
}

/// What may start an operand, for messages.
const OPERAND: &str = "a number, a name or '('";

/// The recursive-descent parser: checks the grammar and writes the steps.
/// Its recursion follows the nesting, bounded by [`nesting`] beforehand.
struct Parser<'a> {
    text: &'a str,
    /// Byte offset of the next character.
    at: usize,
    steps: Vec<Step>,
}

impl Parser<'_> {
    /// The next character that is not a blank (the blanks skipped).
    fn peek(&mut self) -> Option<u8> {
        let b = self.text.as_bytes();
        while self.at < b.len() && matches!(b[self.at], b' ' | b'\t' | b'\r' | b'\n') {
            self.at += 1;
        }
        b.get(self.at).copied()
    }

    /// "found X, expected `expected`" at the next character.
    fn unexpected(&mut self, expected: &str) -> ExprError {
        self.peek();
        let found = self.text[self.at..]
            .chars()
            .next()
            .map(|c| format!("'{c}'"))
            .unwrap_or_else(|| "the end".into());
        ExprError::at(self.at, format!("found {found}, expected {expected}"))
    }

    /// After a sum: the end of the expression (`closing` `None`) or the
    /// closing character, which is consumed; `expected` names what may
    /// come there.
    fn expect_end(&mut self, closing: Option<u8>, expected: &str) -> Result<(), ExprError> {
        let next = self.peek();
        if next == closing {
            self.at += usize::from(closing.is_some());
            Ok(())
        } else {
            Err(self.unexpected(expected))
        }
    }

    fn sum(&mut self) -> Result<(), ExprError> {
        self.product()?;
        loop {
            let step = match self.peek() {
                Some(b'+') => Step::Add,
                Some(b'-') => Step::Subtract,
                _ => return Ok(()),
            };
            self.at += 1;
            self.product()?;
            self.steps.push(step);
        }
    }

    fn product(&mut self) -> Result<(), ExprError> {
        self.unary()?;
        loop {
            let step = match self.peek() {
                Some(b'*') => Step::Multiply,
                Some(b'/') => Step::Divide,
                _ => return Ok(()),
            };
            self.at += 1;
            self.unary()?;
            self.steps.push(step);
        }
    }

    fn unary(&mut self) -> Result<(), ExprError> {
        let mut negative = false;
        while let Some(sign @ (b'+' | b'-')) = self.peek() {
            negative ^= sign == b'-';
            self.at += 1;
        }
        self.power()?;
        if negative {
            self.steps.push(Step::Negate);
        }
        Ok(())
    }

    fn power(&mut self) -> Result<(), ExprError> {
        self.atom()?;
        if self.peek() == Some(b'^') {
            self.at += 1;
            self.unary()?;
            self.steps.push(Step::Power);
        }
        Ok(())
    }

    fn atom(&mut self) -> Result<(), ExprError> {
        let b = self.text.as_bytes();
        let digits_from = |mut i: usize| {
            while i < b.len() && b[i].is_ascii_digit() {
                i += 1;
            }
            i
        };
        match self.peek() {
            Some(c) if c.is_ascii_digit() || c == b'.' => {
                let start = self.at;
                let mut end = digits_from(start);
                if end > start {
                    if b.get(end) == Some(&b'.') {
                        end = digits_from(end + 1);
                    }
                } else {
                    // A leading point needs a digit after it.
                    end = digits_from(start + 1);
                    if end == start + 1 {
                        return Err(self.unexpected(OPERAND));
                    }
                }
                // The exponent, only where a digit follows ("2e" is 2, then e).
                if matches!(b.get(end), Some(b'e' | b'E')) {
                    let sign = usize::from(matches!(b.get(end + 1), Some(b'+' | b'-')));
                    let digits = digits_from(end + 1 + sign);
                    if digits > end + 1 + sign {
                        end = digits;
                    }
                }
                self.at = end;
                self.steps.push(Step::Number { start, end });
                Ok(())
            }
            Some(c) if c.is_ascii_alphabetic() || c == b'_' => {
                let start = self.at;
                let mut end = start;
                while end < b.len() && (b[end].is_ascii_alphanumeric() || b[end] == b'_') {
                    end += 1;
                }
                self.at = end;
                if self.peek() != Some(b'(') {
                    self.steps.push(Step::Name { start, end });
                    return Ok(());
                }
                self.at += 1;
                let mut arguments = 1;
                self.sum()?;
                while self.peek() == Some(b',') {
                    self.at += 1;
                    self.sum()?;
                    arguments += 1;
                }
                self.expect_end(Some(b')'), "an operator, ',' or ')'")?;
                self.steps.push(Step::Call {
                    start,
                    end,
                    arguments,
                });
                Ok(())
            }
            Some(b'(') => {
                self.at += 1;
                self.sum()?;
                self.expect_end(Some(b')'), "an operator or ')'")
            }
            _ => Err(self.unexpected(OPERAND)),
        }
    }
}

/// Adds the parsed steps to `graph`, resolving names through `scope`.
fn add_steps(
    text: &str,
    steps: &[Step],
    graph: &mut Graph,
    scope: &mut dyn Scope,
) -> Result<Id, ExprError> {
    let mut stack: Vec<Id> = Vec::new();
    // Postfix from the parser: an operator always finds its operands.
    let malformed = || ExprError::at(0, "a malformed expression");
    for &step in steps {
        let value = match step {
            Step::Number { start, end } => {
                let digits = &text[start..end];
                let value: f64 = digits
                    .parse()
                    .map_err(|_| ExprError::at(start, "not a number"))?;
                if !value.is_finite() || value.abs() > 1e300 {
                    return Err(ExprError::at(
                        start,
                        format!("the number {digits} is too large (at most 1e300)"),
                    ));
                }
                graph.num(value)
            }
            Step::Name { start, end } => match &text[start..end] {
                "pi" => graph.num(core::f64::consts::PI),
                name => scope
                    .resolve(graph, name)
                    .map_err(|m| ExprError::at(start, m))?,
            },
            Step::Negate => {
                let value = stack.pop().ok_or_else(malformed)?;
                graph.neg(value)
            }
            Step::Call {
                start,
                end,
                arguments,
            } => {
                let first = stack.len().checked_sub(arguments).ok_or_else(malformed)?;
                let value = call(&text[start..end], &stack[first..], graph)
                    .map_err(|m| ExprError::at(start, m))?;
                stack.truncate(first);
                value
            }
            binary => {
                let rhs = stack.pop().ok_or_else(malformed)?;
                let lhs = stack.pop().ok_or_else(malformed)?;
                match binary {
                    Step::Add => graph.add(lhs, rhs),
                    Step::Subtract => graph.sub(lhs, rhs),
                    Step::Multiply => graph.mul(lhs, rhs),
                    Step::Divide => graph.div(lhs, rhs),
                    _ => graph.pow(lhs, rhs),
                }
            }
        };
        stack.push(value);
    }
    match stack.as_slice() {
        [value] => Ok(*value),
        _ => Err(malformed()),
    }
}

/// The functions, by name.
const UNARY: &[(&str, Op)] = &[
    ("sin", Op::Sin),
    ("cos", Op::Cos),
    ("tan", Op::Tan),
    ("asin", Op::Asin),
    ("acos", Op::Acos),
    ("atan", Op::Atan),
    ("sinh", Op::Sinh),
    ("cosh", Op::Cosh),
    ("tanh", Op::Tanh),
    ("exp", Op::Exp),
    ("log", Op::Log),
    ("sqrt", Op::Sqrt),
];

/// Functions refused, and why.
const NON_SMOOTH: &[&str] = &[
    "abs", "min", "max", "sign", "sgn", "floor", "ceil", "round", "mod", "step",
];

fn call(name: &str, args: &[Id], graph: &mut Graph) -> Result<Id, String> {
    let arity = |n: usize| {
        if args.len() == n {
            Ok(())
        } else {
            Err(format!(
                "{name} takes {n} argument{}, found {}",
                if n == 1 { "" } else { "s" },
                args.len()
            ))
        }
    };
    if let Some(&(_, op)) = UNARY.iter().find(|(n, _)| *n == name) {
        arity(1)?;
        return Ok(graph.unary(op, args[0]));
    }
    if name == "atan2" {
        arity(2)?;
        return Ok(graph.atan2(args[0], args[1]));
    }
    if NON_SMOOTH.contains(&name) {
        return Err(format!(
            "{name} is not smooth: the solver needs the Jacobian of the dynamics everywhere \
             (write a smooth approximation, e.g. tanh(x/eps) for sign(x) or sqrt(x^2 + eps^2) for abs(x))"
        ));
    }
    let known: Vec<&str> = UNARY.iter().map(|(n, _)| *n).chain(["atan2"]).collect();
    Err(format!(
        "unknown function '{name}'{} (the functions: {})",
        crate::suggest(name, known.iter().copied()),
        known.join(", ")
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `x` and `y` the graph's two variables; any other name unknown.
    struct Xy;

    impl Scope for Xy {
        fn resolve(&mut self, graph: &mut Graph, name: &str) -> Result<Id, String> {
            match name {
                "x" => Ok(graph.var(0)),
                "y" => Ok(graph.var(1)),
                _ => Err(format!("unknown name '{name}'")),
            }
        }
    }

    fn value(text: &str, x: f64, y: f64) -> Result<f64, ExprError> {
        let mut graph = Graph::default();
        let id = translate(text, &mut graph, &mut Xy)?;
        Ok(graph.value(id, &[x, y]))
    }

    #[test]
    fn precedence_and_associativity_are_the_grammars() {
        let (x, y) = (0.7_f64, -1.3_f64);
        let cases: &[(&str, f64)] = &[
            ("x - y - 2", x - y - 2.0),
            ("x / y * 3", x / y * 3.0),
            ("x + y * 2", x + y * 2.0),
            ("-x^2", -(x * x)),
            ("--x", x),
            ("+-+x", -x),
            ("2^3^2", 512.0),
            ("2^-1", 0.5),
            ("x^-2^2", x.powf(-4.0)),
            ("(x + y) * (x - y)", (x + y) * (x - y)),
            ("sin (x) * cos(y)", x.sin() * y.cos()),
            ("atan2(y, x)", y.atan2(x)),
            ("atan2( y\t,\nx )", y.atan2(x)),
            (
                ".5 * x + 1. + 1.e1 + 2E-1 + 3e+0",
                0.5 * x + 1.0 + 10.0 + 0.2 + 3.0,
            ),
            ("pi", core::f64::consts::PI),
            (
                "exp(-(x*y)^2)/sqrt(2*pi)",
                (-(x * y).powi(2)).exp() / (2.0 * core::f64::consts::PI).sqrt(),
            ),
        ];
        for &(text, expected) in cases {
            let got = value(text, x, y).unwrap_or_else(|e| panic!("{text}: {e:?}"));
            assert!(
                (got - expected).abs() <= 1e-12 * expected.abs().max(1.0),
                "{text}: {got} != {expected}"
            );
        }
    }

    #[test]
    fn a_syntax_error_names_what_was_found_where_and_what_was_expected() {
        let cases: &[(&str, usize, &str)] = &[
            ("", 0, "found the end, expected a number, a name or '('"),
            ("x +", 3, "found the end, expected a number, a name or '('"),
            (
                "2 x",
                2,
                "found 'x', expected an operator or the end of the expression",
            ),
            ("2e", 1, "found 'e', expected an operator"),
            ("x ** 2", 3, "found '*', expected a number, a name or '('"),
            ("(x + 1", 6, "found the end, expected an operator or ')'"),
            ("x + 1)", 5, "found ')', expected an operator or the end"),
            ("sin()", 4, "found ')', expected a number"),
            (
                "atan2(x y)",
                8,
                "found 'y', expected an operator, ',' or ')'",
            ),
            ("x, y", 1, "found ',', expected an operator or the end"),
            (". + x", 0, "found '.', expected a number"),
            ("2 * ω", 4, "found 'ω'"),
        ];
        for &(text, offset, message) in cases {
            let e = value(text, 0.0, 0.0).expect_err(text);
            assert_eq!(e.offset, offset, "{text}: {e:?}");
            assert!(e.message.starts_with(message), "{text}: {e:?}");
        }
    }

    #[test]
    fn syntax_is_checked_before_any_name_is_resolved() {
        // Translation would meet the unknown name first.
        let e = value("nope + (x", 0.0, 0.0).unwrap_err();
        assert!(e.message.starts_with("found the end"), "{e:?}");
        let e = value("nope + x", 0.0, 0.0).unwrap_err();
        assert_eq!((e.offset, e.message.as_str()), (0, "unknown name 'nope'"));
        let e = value("x + 1e400", 0.0, 0.0).unwrap_err();
        assert_eq!(e.offset, 4);
        assert!(e.message.contains("too large"), "{e:?}");
    }
}
