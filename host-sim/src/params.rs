//! A plant's parameters as `(name, f64)` pairs, through its `Serialize`: what a generic
//! plant's trace records of `[params]`.

use serde::ser::{self, Impossible, Serialize, SerializeStruct, Serializer};
use std::fmt;

/// Why a plant's parameters cannot be written as `(name, f64)` pairs.
#[derive(Debug)]
struct NotFlat(String);

impl fmt::Display for NotFlat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for NotFlat {}

impl ser::Error for NotFlat {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        NotFlat(msg.to_string())
    }
}

/// The parameters of a plant, as `(field name, value)` in the order its `Serialize`
/// writes them (for a derived one: the order of the struct's fields).
///
/// The parameters must serialize as a struct (or a newtype around one) whose every
/// field is a number: an `f64` or `f32` (exactly, through `f64`), or an integer that an
/// `f64` holds exactly. Anything else (nested structs, strings, options, sequences) is
/// an error naming the field: a trace holds flat numeric parameters only.
///
/// ```
/// #[derive(serde::Serialize)]
/// struct Mass { dt: f64, mass: f32, steps: u8 }
/// let p = host_sim::trace::flat_params(&Mass { dt: 0.05, mass: 1.5, steps: 3 }).unwrap();
/// assert_eq!(p, vec![("dt".to_owned(), 0.05), ("mass".to_owned(), 1.5), ("steps".to_owned(), 3.0)]);
/// ```
pub fn flat_params<T: Serialize + ?Sized>(params: &T) -> Result<Vec<(String, f64)>, String> {
    params.serialize(Fields).map_err(|e| e.0)
}

/// Serializes the parameters' struct.
struct Fields;

/// Serializes one field's value (`field` names it in errors).
struct Number<'a> {
    field: &'a str,
}

/// The fields collected so far.
struct Collect(Vec<(String, f64)>);

fn not_a_struct<T>(what: &str) -> Result<T, NotFlat> {
    Err(NotFlat(format!(
        "the plant's parameters are {what}: a trace needs a struct of numbers"
    )))
}

macro_rules! refuse {
    ($($method:ident($($arg:ty),*) => $what:expr;)*) => {
        $(
            fn $method(self, $(_: $arg),*) -> Result<Self::Ok, NotFlat> {
                self.refuse($what)
            }
        )*
    };
}

macro_rules! refuse_compound {
    ($refuse:ident) => {
        fn serialize_seq(self, _: Option<usize>) -> Result<Self::SerializeSeq, NotFlat> {
            self.$refuse("a sequence")
        }
        fn serialize_tuple(self, _: usize) -> Result<Self::SerializeTuple, NotFlat> {
            self.$refuse("a tuple")
        }
        fn serialize_tuple_struct(
            self,
            _: &'static str,
            _: usize,
        ) -> Result<Self::SerializeTupleStruct, NotFlat> {
            self.$refuse("a tuple struct")
        }
        fn serialize_tuple_variant(
            self,
            _: &'static str,
            _: u32,
            _: &'static str,
            _: usize,
        ) -> Result<Self::SerializeTupleVariant, NotFlat> {
            self.$refuse("an enum variant")
        }
        fn serialize_map(self, _: Option<usize>) -> Result<Self::SerializeMap, NotFlat> {
            self.$refuse("a map")
        }
        fn serialize_struct_variant(
            self,
            _: &'static str,
            _: u32,
            _: &'static str,
            _: usize,
        ) -> Result<Self::SerializeStructVariant, NotFlat> {
            self.$refuse("an enum variant")
        }
        fn serialize_some<T: Serialize + ?Sized>(self, _: &T) -> Result<Self::Ok, NotFlat> {
            self.refuse("an option")
        }
        fn serialize_newtype_variant<T: Serialize + ?Sized>(
            self,
            _: &'static str,
            _: u32,
            _: &'static str,
            _: &T,
        ) -> Result<Self::Ok, NotFlat> {
            self.refuse("an enum variant")
        }
    };
}

impl Fields {
    fn refuse<T>(self, what: &str) -> Result<T, NotFlat> {
        not_a_struct(what)
    }
}

impl Serializer for Fields {
    type Ok = Vec<(String, f64)>;
    type Error = NotFlat;
    type SerializeSeq = Impossible<Self::Ok, NotFlat>;
    type SerializeTuple = Impossible<Self::Ok, NotFlat>;
    type SerializeTupleStruct = Impossible<Self::Ok, NotFlat>;
    type SerializeTupleVariant = Impossible<Self::Ok, NotFlat>;
    type SerializeMap = Impossible<Self::Ok, NotFlat>;
    type SerializeStruct = Collect;
    type SerializeStructVariant = Impossible<Self::Ok, NotFlat>;

    refuse! {
        serialize_bool(bool) => "a bool";
        serialize_i8(i8) => "a number";
        serialize_i16(i16) => "a number";
        serialize_i32(i32) => "a number";
        serialize_i64(i64) => "a number";
        serialize_u8(u8) => "a number";
        serialize_u16(u16) => "a number";
        serialize_u32(u32) => "a number";
        serialize_u64(u64) => "a number";
        serialize_f32(f32) => "a number";
        serialize_f64(f64) => "a number";
        serialize_char(char) => "a character";
        serialize_str(&str) => "a string";
        serialize_bytes(&[u8]) => "bytes";
        serialize_none() => "an option";
        serialize_unit() => "empty";
        serialize_unit_struct(&'static str) => "a unit struct";
        serialize_unit_variant(&'static str, u32, &'static str) => "an enum variant";
    }
    refuse_compound!(refuse);

    fn serialize_newtype_struct<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        value: &T,
    ) -> Result<Self::Ok, NotFlat> {
        value.serialize(self)
    }

    fn serialize_struct(self, _: &'static str, len: usize) -> Result<Collect, NotFlat> {
        Ok(Collect(Vec::with_capacity(len)))
    }
}

impl SerializeStruct for Collect {
    type Ok = Vec<(String, f64)>;
    type Error = NotFlat;

    fn serialize_field<T: Serialize + ?Sized>(
        &mut self,
        key: &'static str,
        value: &T,
    ) -> Result<(), NotFlat> {
        let x = value.serialize(Number { field: key })?;
        self.0.push((key.to_owned(), x));
        Ok(())
    }

    fn skip_field(&mut self, _key: &'static str) -> Result<(), NotFlat> {
        Ok(())
    }

    fn end(self) -> Result<Self::Ok, NotFlat> {
        Ok(self.0)
    }
}

impl Number<'_> {
    fn refuse<T>(self, what: &str) -> Result<T, NotFlat> {
        Err(NotFlat(format!(
            "parameter {}: {what}, but a trace holds numbers only",
            self.field
        )))
    }

    /// An integer, if an `f64` holds it exactly.
    fn integer(self, x: i128) -> Result<f64, NotFlat> {
        let f = x as f64;
        if f as i128 == x && f.abs() < 9.007_199_254_740_992e15 {
            Ok(f)
        } else {
            Err(NotFlat(format!(
                "parameter {}: {x} is not exactly an f64",
                self.field
            )))
        }
    }
}

impl Serializer for Number<'_> {
    type Ok = f64;
    type Error = NotFlat;
    type SerializeSeq = Impossible<f64, NotFlat>;
    type SerializeTuple = Impossible<f64, NotFlat>;
    type SerializeTupleStruct = Impossible<f64, NotFlat>;
    type SerializeTupleVariant = Impossible<f64, NotFlat>;
    type SerializeMap = Impossible<f64, NotFlat>;
    type SerializeStruct = Impossible<f64, NotFlat>;
    type SerializeStructVariant = Impossible<f64, NotFlat>;

    fn serialize_f64(self, x: f64) -> Result<f64, NotFlat> {
        Ok(x)
    }
    fn serialize_f32(self, x: f32) -> Result<f64, NotFlat> {
        Ok(f64::from(x))
    }
    fn serialize_i8(self, x: i8) -> Result<f64, NotFlat> {
        Ok(f64::from(x))
    }
    fn serialize_i16(self, x: i16) -> Result<f64, NotFlat> {
        Ok(f64::from(x))
    }
    fn serialize_i32(self, x: i32) -> Result<f64, NotFlat> {
        Ok(f64::from(x))
    }
    fn serialize_i64(self, x: i64) -> Result<f64, NotFlat> {
        self.integer(i128::from(x))
    }
    fn serialize_u8(self, x: u8) -> Result<f64, NotFlat> {
        Ok(f64::from(x))
    }
    fn serialize_u16(self, x: u16) -> Result<f64, NotFlat> {
        Ok(f64::from(x))
    }
    fn serialize_u32(self, x: u32) -> Result<f64, NotFlat> {
        Ok(f64::from(x))
    }
    fn serialize_u64(self, x: u64) -> Result<f64, NotFlat> {
        self.integer(i128::from(x))
    }
    fn serialize_newtype_struct<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        value: &T,
    ) -> Result<f64, NotFlat> {
        value.serialize(self)
    }

    refuse! {
        serialize_bool(bool) => "a bool";
        serialize_char(char) => "a character";
        serialize_str(&str) => "a string";
        serialize_bytes(&[u8]) => "bytes";
        serialize_none() => "an option";
        serialize_unit() => "empty";
        serialize_unit_struct(&'static str) => "a unit struct";
        serialize_unit_variant(&'static str, u32, &'static str) => "an enum variant";
    }
    refuse_compound!(refuse);

    fn serialize_struct(self, _: &'static str, _: usize) -> Result<Self::SerializeStruct, NotFlat> {
        self.refuse("a struct")
    }
}

#[cfg(test)]
mod tests {
    use super::flat_params;
    use serde::Serialize;

    #[derive(Serialize)]
    struct Inner {
        a: f64,
    }

    #[derive(Serialize)]
    struct Nested {
        dt: f64,
        inner: Inner,
    }

    #[derive(Serialize)]
    struct Wrapped(Inner);

    #[derive(Serialize)]
    struct Odd {
        big: u64,
        name: String,
    }

    #[test]
    fn only_flat_structs_of_numbers_are_parameters() {
        assert_eq!(
            flat_params(&Wrapped(Inner { a: -0.0 })).expect("a newtype"),
            vec![("a".to_owned(), -0.0)]
        );
        let e = flat_params(&Nested {
            dt: 0.1,
            inner: Inner { a: 1.0 },
        })
        .expect_err("nested");
        assert_eq!(
            e,
            "parameter inner: a struct, but a trace holds numbers only"
        );
        let e = flat_params(&Odd {
            big: u64::MAX,
            name: "x".into(),
        })
        .expect_err("too big");
        assert!(e.contains("parameter big"), "{e}");
        assert!(flat_params(&1.0f64)
            .expect_err("a number")
            .contains("a struct of numbers"));
        assert!(flat_params(&vec![1.0]).is_err());
    }
}
