//! A fingerprint of the serde shape of a value: struct and field names in order, variant
//! names, primitive types and sequence lengths, but no values.
//!
//! postcard is not self-describing, so bytes written by a build whose instance data has its
//! fields in another order decode without complaint into the wrong fields. Two builds whose
//! canonical instance data has the same shape read each other's bytes correctly; the shape
//! is what a serialised state records to tell them apart.
//!
//! The shape is that of one value: the contents of a `None` or of an enum variant it does
//! not take are not seen. The snapshot header therefore also hashes the crate version, the
//! type's name and its size.

use serde::ser::{self, Serialize, Serializer};
use sha2::{Digest, Sha256};

/// Hashes the shape of `value` into `hasher`.
pub fn hash_shape<T: Serialize + ?Sized>(
    value: &T,
    hasher: &mut Sha256,
) -> Result<(), postcard::Error> {
    value.serialize(&mut Shape::new(hasher))
}

/// The first NaN or infinite number in `value`, with the name of the struct field that
/// holds it (the innermost one): what a serialised FMU state must not carry either way.
pub fn first_non_finite<T: Serialize + ?Sized>(
    value: &T,
) -> Result<Option<(&'static str, f64)>, postcard::Error> {
    let mut hasher = Sha256::new();
    let mut shape = Shape::new(&mut hasher);
    value.serialize(&mut shape)?;
    Ok(shape.non_finite)
}

/// A serde serializer that records the shape of what it is given, and on the way the
/// first number that is not finite.
struct Shape<'h> {
    hasher: &'h mut Sha256,
    /// The struct field being walked.
    field: &'static str,
    non_finite: Option<(&'static str, f64)>,
}

impl<'h> Shape<'h> {
    fn new(hasher: &'h mut Sha256) -> Self {
        Self {
            hasher,
            field: "",
            non_finite: None,
        }
    }

    fn number(&mut self, kind: &str, value: f64) {
        self.token(kind, "");
        if !value.is_finite() && self.non_finite.is_none() {
            self.non_finite = Some((self.field, value));
        }
    }
}

impl Shape<'_> {
    /// One token, length-prefixed so that token boundaries are part of the hash.
    fn token(&mut self, kind: &str, name: &str) {
        for part in [kind, name] {
            self.hasher.update((part.len() as u64).to_le_bytes());
            self.hasher.update(part.as_bytes());
        }
    }

    /// A token with a length; an unknown length counts as `u64::MAX`.
    fn count(&mut self, kind: &str, len: Option<usize>) {
        self.token(kind, "");
        let len = len.map_or(u64::MAX, |n| n as u64);
        self.hasher.update(len.to_le_bytes());
    }
}

type Done = Result<(), postcard::Error>;

impl Serializer for &mut Shape<'_> {
    type Ok = ();
    type Error = postcard::Error;
    type SerializeSeq = Self;
    type SerializeTuple = Self;
    type SerializeTupleStruct = Self;
    type SerializeTupleVariant = Self;
    type SerializeMap = Self;
    type SerializeStruct = Self;
    type SerializeStructVariant = Self;

    fn serialize_bool(self, _: bool) -> Done {
        self.token("bool", "");
        Ok(())
    }
    fn serialize_i8(self, _: i8) -> Done {
        self.token("i8", "");
        Ok(())
    }
    fn serialize_i16(self, _: i16) -> Done {
        self.token("i16", "");
        Ok(())
    }
    fn serialize_i32(self, _: i32) -> Done {
        self.token("i32", "");
        Ok(())
    }
    fn serialize_i64(self, _: i64) -> Done {
        self.token("i64", "");
        Ok(())
    }
    fn serialize_i128(self, _: i128) -> Done {
        self.token("i128", "");
        Ok(())
    }
    fn serialize_u8(self, _: u8) -> Done {
        self.token("u8", "");
        Ok(())
    }
    fn serialize_u16(self, _: u16) -> Done {
        self.token("u16", "");
        Ok(())
    }
    fn serialize_u32(self, _: u32) -> Done {
        self.token("u32", "");
        Ok(())
    }
    fn serialize_u64(self, _: u64) -> Done {
        self.token("u64", "");
        Ok(())
    }
    fn serialize_u128(self, _: u128) -> Done {
        self.token("u128", "");
        Ok(())
    }
    fn serialize_f32(self, value: f32) -> Done {
        self.number("f32", f64::from(value));
        Ok(())
    }
    fn serialize_f64(self, value: f64) -> Done {
        self.number("f64", value);
        Ok(())
    }
    fn serialize_char(self, _: char) -> Done {
        self.token("char", "");
        Ok(())
    }
    fn serialize_str(self, _: &str) -> Done {
        self.token("str", "");
        Ok(())
    }
    fn serialize_bytes(self, _: &[u8]) -> Done {
        self.token("bytes", "");
        Ok(())
    }
    fn serialize_none(self) -> Done {
        self.token("none", "");
        Ok(())
    }
    fn serialize_some<T: Serialize + ?Sized>(self, value: &T) -> Done {
        self.token("some", "");
        value.serialize(self)
    }
    fn serialize_unit(self) -> Done {
        self.token("unit", "");
        Ok(())
    }
    fn serialize_unit_struct(self, name: &'static str) -> Done {
        self.token("unit_struct", name);
        Ok(())
    }
    fn serialize_unit_variant(self, name: &'static str, _: u32, variant: &'static str) -> Done {
        self.token("unit_variant", name);
        self.token("variant", variant);
        Ok(())
    }
    fn serialize_newtype_struct<T: Serialize + ?Sized>(
        self,
        name: &'static str,
        value: &T,
    ) -> Done {
        self.token("newtype_struct", name);
        value.serialize(self)
    }
    fn serialize_newtype_variant<T: Serialize + ?Sized>(
        self,
        name: &'static str,
        _: u32,
        variant: &'static str,
        value: &T,
    ) -> Done {
        self.token("newtype_variant", name);
        self.token("variant", variant);
        value.serialize(self)
    }
    fn serialize_seq(self, len: Option<usize>) -> Result<Self, postcard::Error> {
        self.count("seq", len);
        Ok(self)
    }
    fn serialize_tuple(self, len: usize) -> Result<Self, postcard::Error> {
        self.count("tuple", Some(len));
        Ok(self)
    }
    fn serialize_tuple_struct(
        self,
        name: &'static str,
        len: usize,
    ) -> Result<Self, postcard::Error> {
        self.token("tuple_struct", name);
        self.count("len", Some(len));
        Ok(self)
    }
    fn serialize_tuple_variant(
        self,
        name: &'static str,
        _: u32,
        variant: &'static str,
        len: usize,
    ) -> Result<Self, postcard::Error> {
        self.token("tuple_variant", name);
        self.token("variant", variant);
        self.count("len", Some(len));
        Ok(self)
    }
    fn serialize_map(self, len: Option<usize>) -> Result<Self, postcard::Error> {
        self.count("map", len);
        Ok(self)
    }
    fn serialize_struct(self, name: &'static str, len: usize) -> Result<Self, postcard::Error> {
        self.token("struct", name);
        self.count("len", Some(len));
        Ok(self)
    }
    fn serialize_struct_variant(
        self,
        name: &'static str,
        _: u32,
        variant: &'static str,
        len: usize,
    ) -> Result<Self, postcard::Error> {
        self.token("struct_variant", name);
        self.token("variant", variant);
        self.count("len", Some(len));
        Ok(self)
    }
    fn is_human_readable(&self) -> bool {
        // The shape must be that of the postcard encoding, which is not human-readable.
        false
    }
}

impl ser::SerializeSeq for &mut Shape<'_> {
    type Ok = ();
    type Error = postcard::Error;
    fn serialize_element<T: Serialize + ?Sized>(&mut self, value: &T) -> Done {
        value.serialize(&mut **self)
    }
    fn end(self) -> Done {
        self.token("end", "");
        Ok(())
    }
}

impl ser::SerializeTuple for &mut Shape<'_> {
    type Ok = ();
    type Error = postcard::Error;
    fn serialize_element<T: Serialize + ?Sized>(&mut self, value: &T) -> Done {
        value.serialize(&mut **self)
    }
    fn end(self) -> Done {
        self.token("end", "");
        Ok(())
    }
}

impl ser::SerializeTupleStruct for &mut Shape<'_> {
    type Ok = ();
    type Error = postcard::Error;
    fn serialize_field<T: Serialize + ?Sized>(&mut self, value: &T) -> Done {
        value.serialize(&mut **self)
    }
    fn end(self) -> Done {
        self.token("end", "");
        Ok(())
    }
}

impl ser::SerializeTupleVariant for &mut Shape<'_> {
    type Ok = ();
    type Error = postcard::Error;
    fn serialize_field<T: Serialize + ?Sized>(&mut self, value: &T) -> Done {
        value.serialize(&mut **self)
    }
    fn end(self) -> Done {
        self.token("end", "");
        Ok(())
    }
}

impl ser::SerializeMap for &mut Shape<'_> {
    type Ok = ();
    type Error = postcard::Error;
    fn serialize_key<T: Serialize + ?Sized>(&mut self, key: &T) -> Done {
        key.serialize(&mut **self)
    }
    fn serialize_value<T: Serialize + ?Sized>(&mut self, value: &T) -> Done {
        value.serialize(&mut **self)
    }
    fn end(self) -> Done {
        self.token("end", "");
        Ok(())
    }
}

impl ser::SerializeStruct for &mut Shape<'_> {
    type Ok = ();
    type Error = postcard::Error;
    fn serialize_field<T: Serialize + ?Sized>(&mut self, key: &'static str, value: &T) -> Done {
        self.token("field", key);
        self.field = key;
        value.serialize(&mut **self)
    }
    fn skip_field(&mut self, key: &'static str) -> Done {
        // postcard writes nothing for a skipped field, but a build that skips it reads
        // different bytes from one that does not.
        self.token("skipped", key);
        Ok(())
    }
    fn end(self) -> Done {
        self.token("end", "");
        Ok(())
    }
}

impl ser::SerializeStructVariant for &mut Shape<'_> {
    type Ok = ();
    type Error = postcard::Error;
    fn serialize_field<T: Serialize + ?Sized>(&mut self, key: &'static str, value: &T) -> Done {
        self.token("field", key);
        self.field = key;
        value.serialize(&mut **self)
    }
    fn skip_field(&mut self, key: &'static str) -> Done {
        self.token("skipped", key);
        Ok(())
    }
    fn end(self) -> Done {
        self.token("end", "");
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two builds of one struct: the same name and field types, the fields swapped.
    mod before {
        #[derive(serde::Serialize)]
        pub struct Data {
            pub stiffness: f64,
            pub damping: f64,
            pub nodes: Vec<u8>,
        }
    }

    mod after {
        #[derive(serde::Serialize)]
        pub struct Data {
            pub damping: f64,
            pub stiffness: f64,
            pub nodes: Vec<u8>,
        }
    }

    fn digest<T: Serialize>(value: &T) -> Vec<u8> {
        let mut hasher = Sha256::new();
        hash_shape(value, &mut hasher).unwrap();
        hasher.finalize().to_vec()
    }

    #[test]
    fn swapped_fields_of_one_type_change_the_shape_although_the_bytes_would_not() {
        let old = before::Data {
            stiffness: 1.0,
            damping: 2.0,
            nodes: vec![3],
        };
        let new = after::Data {
            damping: 1.0,
            stiffness: 2.0,
            nodes: vec![3],
        };
        assert_eq!(
            postcard::to_allocvec(&old).unwrap(),
            postcard::to_allocvec(&new).unwrap(),
            "postcard alone cannot tell them apart"
        );
        assert_ne!(digest(&old), digest(&new));
    }

    #[test]
    fn values_do_not_change_the_shape_but_lengths_and_variants_do() {
        let a = before::Data {
            stiffness: 1.0,
            damping: 2.0,
            nodes: vec![3],
        };
        let b = before::Data {
            stiffness: -7.5,
            damping: f64::NAN,
            nodes: vec![200],
        };
        assert_eq!(digest(&a), digest(&b));
        let longer = before::Data {
            nodes: vec![3, 4],
            ..a
        };
        assert_ne!(digest(&longer), digest(&b));
        assert_ne!(digest(&Some(1.0f64)), digest(&None::<f64>));
        assert_ne!(digest(&1.0f64), digest(&1.0f32));
    }

    #[test]
    fn the_first_non_finite_number_is_found_with_its_field() {
        let finite = before::Data {
            stiffness: f64::MAX,
            damping: -0.0,
            nodes: vec![3],
        };
        assert_eq!(first_non_finite(&finite).unwrap(), None);
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let data = before::Data {
                stiffness: 1.0,
                damping: bad,
                nodes: vec![3],
            };
            let (field, value) = first_non_finite(&data).unwrap().expect("found");
            assert_eq!(field, "damping");
            assert_eq!(value.to_bits(), bad.to_bits());
        }
        assert_eq!(
            first_non_finite(&(1.0f64, f32::NAN))
                .unwrap()
                .map(|(f, _)| f),
            Some("")
        );
        // The shape, and with it the build tag, does not depend on the search.
        let nan = before::Data {
            stiffness: f64::NAN,
            damping: -0.0,
            nodes: vec![3],
        };
        assert_eq!(digest(&nan), digest(&finite));
    }
}
