//! Field descriptions of the samples, generated from their definitions.
//!
//! Why: a recording stores every sample with a `ros2msg` schema that names each field, its
//! type and what it means, and the CDR encoding follows serde's field order. Written by hand
//! next to the struct, such a table drifts as soon as a field is added, renamed or retyped.
//! [`message!`](crate::message!) wraps the struct definition instead: from one field list it
//! emits the struct and a [`MessageDesc`] naming each field (its name, its type as
//! [`FieldType`] and a one-line, ASCII description for the schema's comment), so the schema
//! cannot say anything the struct does not. The recording crate turns a description into
//! schema text; this crate knows nothing of ROS.
//!
//! Only the types the samples use are described: `u8`, `u32`, `u64`, `i64`, `f64`, fixed
//! arrays of them and nested described structs.

/// The type of one field.
#[derive(Debug, Clone, Copy)]
pub enum FieldType {
    /// `u8`.
    U8,
    /// `u32`.
    U32,
    /// `u64`.
    U64,
    /// `i64`.
    I64,
    /// `f64`.
    F64,
    /// `[T; N]`.
    Array(&'static FieldType, usize),
    /// A nested struct defined with [`message!`](crate::message!).
    Message(&'static MessageDesc),
}

/// One field of a described struct, in declaration order.
#[derive(Debug, Clone, Copy)]
pub struct Field {
    /// The field's name.
    pub name: &'static str,
    /// What it holds and in which unit (one line, for the schema's comment).
    pub comment: &'static str,
    /// Its type.
    pub ty: FieldType,
}

/// A described struct: its name and its fields in declaration order.
#[derive(Debug, Clone, Copy)]
pub struct MessageDesc {
    /// The struct's name.
    pub name: &'static str,
    /// Its fields.
    pub fields: &'static [Field],
}

/// A type with a [`FieldType`]: the primitives, arrays of described types and the structs
/// defined with [`message!`](crate::message!).
pub trait Described {
    /// The type's description.
    const TYPE: FieldType;
}

/// A struct defined with [`message!`](crate::message!).
pub trait Message: Described {
    /// Its fields.
    const MESSAGE: MessageDesc;
}

macro_rules! primitive {
    ($($t:ty => $v:ident),*) => {
        $(impl Described for $t {
            const TYPE: FieldType = FieldType::$v;
        })*
    };
}
primitive!(u8 => U8, u32 => U32, u64 => U64, i64 => I64, f64 => F64);

impl<T: Described, const N: usize> Described for [T; N] {
    const TYPE: FieldType = FieldType::Array(&T::TYPE, N);
}

/// Define a struct and its [`Message`] description from one field list.
///
/// Each field carries its doc comment and then `#[msg("...")]`, the one-line description
/// the recording's schema gives it; the macro emits the struct (without the `#[msg]`
/// attributes) and the [`Described`] and [`Message`] implementations. Fields take doc
/// comments and `#[msg]` only.
#[macro_export]
macro_rules! message {
    (
        $(#[$attr:meta])*
        $vis:vis struct $name:ident {
            $(
                $(#[doc = $doc:literal])*
                #[msg($comment:literal)]
                $fvis:vis $field:ident : $fty:ty
            ),* $(,)?
        }
    ) => {
        $(#[$attr])*
        $vis struct $name {
            $(
                $(#[doc = $doc])*
                $fvis $field: $fty,
            )*
        }

        impl $crate::message::Message for $name {
            const MESSAGE: $crate::message::MessageDesc = $crate::message::MessageDesc {
                name: stringify!($name),
                fields: &[$(
                    $crate::message::Field {
                        name: stringify!($field),
                        comment: $comment,
                        ty: <$fty as $crate::message::Described>::TYPE,
                    },
                )*],
            };
        }

        impl $crate::message::Described for $name {
            const TYPE: $crate::message::FieldType = $crate::message::FieldType::Message(
                &<$name as $crate::message::Message>::MESSAGE,
            );
        }
    };
}
