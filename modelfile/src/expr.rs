//! The expression grammar (pest) and its translation into the graph.
//!
//! ```text
//! sum     = product (("+" | "-") product)*
//! product = unary (("*" | "/") unary)*
//! unary   = ("-" | "+")* power
//! power   = atom ("^" unary)?            right-associative, binds tighter than unary minus
//! atom    = number | call | name | "(" sum ")"
//! call    = name "(" sum ("," sum)* ")"
//! ```
//!
//! Names are resolved by the caller ([`Scope`]); functions are the smooth
//! ones the solver can differentiate.

use pest::iterators::Pair;
use pest::Parser;
use pest_derive::Parser;

use mintime_core::tape::Op;

use crate::graph::{Graph, Id};

mod grammar {
    #![allow(missing_docs)]
    use super::*;
    #[derive(Parser)]
    #[grammar_inline = r#"
WHITESPACE = _{ " " | "\t" | "\r" | "\n" }
expression = { SOI ~ sum ~ EOI }
sum = { product ~ (add_op ~ product)* }
add_op = { "+" | "-" }
product = { unary ~ (mul_op ~ unary)* }
mul_op = { "*" | "/" }
unary = { sign* ~ power }
sign = { "-" | "+" }
power = { atom ~ ("^" ~ unary)? }
atom = _{ number | call | name | "(" ~ sum ~ ")" }
call = { name ~ "(" ~ sum ~ ("," ~ sum)* ~ ")" }
number = @{ (ASCII_DIGIT+ ~ ("." ~ ASCII_DIGIT*)? | "." ~ ASCII_DIGIT+) ~ (^"e" ~ ("+" | "-")? ~ ASCII_DIGIT+)? }
name = @{ (ASCII_ALPHA | "_") ~ (ASCII_ALPHANUMERIC | "_")* }
"#]
    pub(super) struct Grammar;
}
use grammar::{Grammar, Rule};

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
    let mut pairs = Grammar::parse(Rule::expression, text).map_err(|e| {
        let offset = match e.location {
            pest::error::InputLocation::Pos(p) => p,
            pest::error::InputLocation::Span((p, _)) => p,
        };
        let found = text[offset.min(text.len())..]
            .chars()
            .next()
            .map(|c| format!("'{c}'"))
            .unwrap_or_else(|| "the end".into());
        let expected = match &e.variant {
            pest::error::ErrorVariant::ParsingError { positives, .. } => describe(positives),
            pest::error::ErrorVariant::CustomError { message } => message.clone(),
        };
        ExprError::at(offset, format!("found {found}, expected {expected}"))
    })?;
    let sum = pairs
        .next()
        .and_then(|p| p.into_inner().next())
        .ok_or_else(|| ExprError::at(0, "an empty expression"))?;
    build(sum, graph, scope)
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

fn describe(rules: &[Rule]) -> String {
    let mut names: Vec<&str> = rules
        .iter()
        .map(|r| match r {
            Rule::add_op | Rule::mul_op => "an operator",
            Rule::number | Rule::name | Rule::call | Rule::unary | Rule::sum => {
                "a number, a name or '('"
            }
            Rule::EOI => "the end of the expression",
            _ => "an expression",
        })
        .collect();
    names.sort_unstable();
    names.dedup();
    if names.is_empty() {
        "an expression".into()
    } else {
        names.join(" or ")
    }
}

fn build(pair: Pair<'_, Rule>, graph: &mut Graph, scope: &mut dyn Scope) -> Result<Id, ExprError> {
    let offset = pair.as_span().start();
    match pair.as_rule() {
        Rule::sum | Rule::product => {
            let mut inner = pair.into_inner();
            let first = inner.next().ok_or_else(|| ExprError::at(offset, "empty"))?;
            let mut acc = build(first, graph, scope)?;
            while let Some(op) = inner.next() {
                let rhs = inner
                    .next()
                    .ok_or_else(|| ExprError::at(offset, "an operator without operand"))?;
                let rhs = build(rhs, graph, scope)?;
                acc = match op.as_str() {
                    "+" => graph.add(acc, rhs),
                    "-" => graph.sub(acc, rhs),
                    "*" => graph.mul(acc, rhs),
                    _ => graph.div(acc, rhs),
                };
            }
            Ok(acc)
        }
        Rule::unary => {
            let mut negative = false;
            let mut value = None;
            for p in pair.into_inner() {
                match p.as_rule() {
                    Rule::sign => negative ^= p.as_str() == "-",
                    _ => value = Some(build(p, graph, scope)?),
                }
            }
            let value = value.ok_or_else(|| ExprError::at(offset, "a sign without operand"))?;
            Ok(if negative { graph.neg(value) } else { value })
        }
        Rule::power => {
            let mut inner = pair.into_inner();
            let base = inner.next().ok_or_else(|| ExprError::at(offset, "empty"))?;
            let base = build(base, graph, scope)?;
            match inner.next() {
                Some(exponent) => {
                    let e = build(exponent, graph, scope)?;
                    Ok(graph.pow(base, e))
                }
                None => Ok(base),
            }
        }
        Rule::number => {
            let value: f64 = pair
                .as_str()
                .parse()
                .map_err(|_| ExprError::at(offset, "not a number"))?;
            if !value.is_finite() || value.abs() > 1e300 {
                return Err(ExprError::at(
                    offset,
                    format!("the number {} is too large (at most 1e300)", pair.as_str()),
                ));
            }
            Ok(graph.num(value))
        }
        Rule::name => {
            let name = pair.as_str();
            if name == "pi" {
                return Ok(graph.num(core::f64::consts::PI));
            }
            scope
                .resolve(graph, name)
                .map_err(|m| ExprError::at(offset, m))
        }
        Rule::call => {
            let mut inner = pair.into_inner();
            let name = inner.next().ok_or_else(|| ExprError::at(offset, "empty"))?;
            let fname = name.as_str();
            let mut args = Vec::new();
            for a in inner {
                args.push(build(a, graph, scope)?);
            }
            call(fname, &args, graph).map_err(|m| ExprError::at(offset, m))
        }
        _ => Err(ExprError::at(offset, "unexpected input")),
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
