//! The one error type returned by every public call that can refuse its input.

use crate::handle::{BodyHandle, JointHandle};
use std::fmt;

/// Why a call was refused. A call that returns an error has changed nothing.
#[derive(Clone, Debug, PartialEq)]
pub enum Error {
    /// An argument is out of its domain: not finite, not positive, a zero
    /// normal, coinciding anchors, a fixed body given a velocity, …
    InvalidArgument {
        /// The name of the offending argument, as in the function signature
        /// or the field of the description struct.
        argument: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// The body was removed from this world.
    StaleBody(BodyHandle),
    /// The joint was removed, or its body was.
    StaleJoint(JointHandle),
    /// The body handle was made by another world.
    ForeignBody(BodyHandle),
    /// The joint handle was made by another world.
    ForeignJoint(JointHandle),
    /// A snapshot could not be decoded.
    BadSnapshot(String),
}

impl Error {
    pub(crate) fn invalid(argument: &'static str, reason: impl Into<String>) -> Self {
        Error::InvalidArgument { argument, reason: reason.into() }
    }

    /// The argument an [`Error::InvalidArgument`] names, if this is one.
    pub fn argument(&self) -> Option<&'static str> {
        match self {
            Error::InvalidArgument { argument, .. } => Some(argument),
            _ => None,
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::InvalidArgument { argument, reason } => write!(f, "invalid `{argument}`: {reason}"),
            Error::StaleBody(h) => write!(f, "body {h:?} was removed from this world"),
            Error::StaleJoint(h) => write!(f, "joint {h:?} was removed from this world (or one of its bodies was)"),
            Error::ForeignBody(h) => write!(f, "body {h:?} belongs to another world"),
            Error::ForeignJoint(h) => write!(f, "joint {h:?} belongs to another world"),
            Error::BadSnapshot(why) => write!(f, "bad snapshot: {why}"),
        }
    }
}

impl std::error::Error for Error {}
