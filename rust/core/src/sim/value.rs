//! The dynamically typed value of a scenario override (what a Python keyword argument converts
//! to), and its typed readers: each names the override key in its error
//! ([`CoreError::InvalidParameter`]). Ranges are checked later, by `Scenario::validated`.
use std::fmt;

use crate::error::{CoreError, Result};
use crate::geometry::Point;

/// A dynamically typed override value (what a Python keyword argument converts to).
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// `None`.
    None,
    /// A boolean.
    Bool(bool),
    /// An integer.
    Int(i64),
    /// A float.
    Float(f64),
    /// A string.
    Str(String),
    /// A sequence (tuple, list).
    List(Vec<Value>),
    /// A float array with its shape (row-major), e.g. a 2-D SNR map.
    Array {
        /// The shape.
        shape: Vec<usize>,
        /// Row-major entries.
        data: Vec<f64>,
    },
}

impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::None => write!(f, "None"),
            Self::Bool(b) => write!(f, "{}", if *b { "True" } else { "False" }),
            Self::Int(i) => write!(f, "{i}"),
            Self::Float(x) => write!(f, "{x}"),
            Self::Str(s) => write!(f, "{s:?}"),
            Self::List(v) => {
                write!(f, "(")?;
                for (i, x) in v.iter().enumerate() {
                    if i > 0 {
                        write!(f, ", ")?;
                    }
                    write!(f, "{x}")?;
                }
                write!(f, ")")
            }
            Self::Array { shape, .. } => write!(f, "array of shape {shape:?}"),
        }
    }
}

impl Value {
    /// A number (an integer converts).
    pub(super) fn float(&self, key: &str) -> Result<f64> {
        match *self {
            Self::Float(x) => Ok(x),
            Self::Int(i) => Ok(i as f64),
            _ => Err(type_error(key, "a number", self)),
        }
    }

    /// `None` or a number.
    pub(super) fn opt_float(&self, key: &str) -> Result<Option<f64>> {
        if *self == Self::None { Ok(None) } else { self.float(key).map(Some) }
    }

    /// A non-negative integer.
    pub(crate) fn count(&self, key: &str) -> Result<usize> {
        match *self {
            Self::Int(i) if i >= 0 => Ok(i as usize),
            Self::Int(i) => Err(CoreError::invalid(key, format!("must be >= 0, got {i}"))),
            _ => Err(type_error(key, "an integer", self)),
        }
    }

    /// A bool (an integer does not convert).
    pub(super) fn boolean(&self, key: &str) -> Result<bool> {
        match *self {
            Self::Bool(b) => Ok(b),
            _ => Err(type_error(key, "a bool", self)),
        }
    }

    /// A string.
    pub(super) fn string(&self, key: &str) -> Result<&str> {
        match self {
            Self::Str(s) => Ok(s),
            _ => Err(type_error(key, "a string", self)),
        }
    }

    /// All numbers of a (possibly nested) list or array, row-major, with the outer shape.
    pub(crate) fn floats(&self, key: &str) -> Result<(Vec<usize>, Vec<f64>)> {
        match self {
            Self::Array { shape, data } => Ok((shape.clone(), data.clone())),
            Self::List(items) => {
                let mut data = Vec::new();
                let mut inner: Option<Vec<usize>> = None;
                for item in items {
                    let (s, d) = match item {
                        Self::Float(_) | Self::Int(_) => (Vec::new(), vec![item.float(key)?]),
                        _ => item.floats(key)?,
                    };
                    if inner.get_or_insert_with(|| s.clone()) != &s {
                        return Err(CoreError::invalid(key, format!("ragged sequence {self}")));
                    }
                    data.extend(d);
                }
                let mut shape = vec![items.len()];
                shape.extend(inner.unwrap_or_default());
                Ok((shape, data))
            }
            _ => Err(type_error(key, "a sequence of numbers", self)),
        }
    }

    /// Exactly `n` numbers (any nesting with `n` entries, e.g. a 2x2 matrix as 4 numbers).
    pub(super) fn fixed<const N: usize>(&self, key: &str) -> Result<[f64; N]> {
        let (shape, data) = self.floats(key)?;
        <[f64; N]>::try_from(data)
            .map_err(|_| CoreError::invalid(key, format!("must have {N} entries, got shape {shape:?}")))
    }

    /// `None` or a point (2 numbers) [m].
    pub(super) fn opt_point(&self, key: &str) -> Result<Option<Point>> {
        if *self == Self::None { Ok(None) } else { self.fixed::<2>(key).map(Some) }
    }

    /// `(H, W)` from a pair of integers, or `(n, n)` from one.
    pub(super) fn pair_usize(&self, key: &str) -> Result<(usize, usize)> {
        match self {
            Self::List(v) if v.len() == 2 => Ok((v[0].count(key)?, v[1].count(key)?)),
            Self::Int(_) => {
                let n = self.count(key)?;
                Ok((n, n))
            }
            _ => Err(type_error(key, "an integer or a pair of integers (H, W)", self)),
        }
    }
}

fn type_error(key: &str, expected: &str, got: &Value) -> CoreError {
    CoreError::invalid(key, format!("must be {expected}, got {got}"))
}

/// A list of floats.
pub(crate) fn float_list(v: &[f64]) -> Value {
    Value::List(v.iter().map(|x| Value::Float(*x)).collect())
}

/// `None` or a float.
pub(super) fn opt_float_value(v: Option<f64>) -> Value {
    v.map_or(Value::None, Value::Float)
}

/// Rectangles `[x0, y0, x1, y1]` [m]: a (possibly empty) list of 4-number sequences, or an (n, 4) array.
pub(super) fn rects(key: &str, v: &Value) -> Result<Vec<[f64; 4]>> {
    match v {
        Value::List(items) if items.is_empty() => Ok(Vec::new()),
        _ => {
            let (shape, data) = v.floats(key)?;
            if shape.len() != 2 || shape[1] != 4 {
                return Err(CoreError::invalid(
                    key,
                    format!("must be a list of (x0, y0, x1, y1), got shape {shape:?}"),
                ));
            }
            Ok(data.chunks_exact(4).map(|c| [c[0], c[1], c[2], c[3]]).collect())
        }
    }
}
