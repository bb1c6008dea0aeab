//! The serde of the controller's scene syntax, written once for every law: a law's spec is a
//! plain struct in its own file (`PiGains { kp, ki }`), and the registry's enum writes and
//! reads it as the struct variant every scene uses (`PI(kp: 3.0, ki: 4.0)` in RON,
//! `{"PI": {"kp": 3.0, "ki": 4.0}}` in JSON), byte for byte what a derived enum with struct
//! variants gives. [`AsStructVariant`] turns the struct's serialization into the variant's;
//! [`Fields`] reads the variant's fields into the struct with its own derived
//! `Deserialize` (its field names, defaults and `deny_unknown_fields` errors);
//! [`VariantName`] reads the variant's name.

use serde::de::value::{MapAccessDeserializer, SeqAccessDeserializer};
use serde::de::{self, DeserializeSeed, MapAccess, SeqAccess, Visitor};
use serde::ser::{self, Impossible, Serialize, SerializeStruct, SerializeStructVariant, Serializer};
use std::fmt;
use std::marker::PhantomData;

/// Serializes a struct as the variant `variant` of the enum `name` (its `index`-th).
pub struct AsStructVariant<S> {
    /// The serializer of the enum.
    pub inner: S,
    /// The enum's name.
    pub name: &'static str,
    /// The variant's index.
    pub index: u32,
    /// The variant's name.
    pub variant: &'static str,
}

/// A struct's fields, written as the fields of a struct variant.
pub struct StructFields<V>(V);

impl<V: SerializeStructVariant> SerializeStruct for StructFields<V> {
    type Ok = V::Ok;
    type Error = V::Error;
    fn serialize_field<T: ?Sized + Serialize>(&mut self, key: &'static str, value: &T) -> Result<(), V::Error> {
        self.0.serialize_field(key, value)
    }
    fn skip_field(&mut self, key: &'static str) -> Result<(), V::Error> {
        self.0.skip_field(key)
    }
    fn end(self) -> Result<V::Ok, V::Error> {
        self.0.end()
    }
}

macro_rules! not_a_struct {
    ($($method:ident($($arg:ty),*)),* $(,)?) => {
        $(fn $method(self, $(_: $arg),*) -> Result<S::Ok, S::Error> {
            Err(ser::Error::custom(format!("{}::{} is written from a struct", self.name, self.variant)))
        })*
    };
}

impl<S: Serializer> Serializer for AsStructVariant<S> {
    type Ok = S::Ok;
    type Error = S::Error;
    type SerializeSeq = Impossible<S::Ok, S::Error>;
    type SerializeTuple = Impossible<S::Ok, S::Error>;
    type SerializeTupleStruct = Impossible<S::Ok, S::Error>;
    type SerializeTupleVariant = Impossible<S::Ok, S::Error>;
    type SerializeMap = Impossible<S::Ok, S::Error>;
    type SerializeStruct = StructFields<S::SerializeStructVariant>;
    type SerializeStructVariant = Impossible<S::Ok, S::Error>;

    fn serialize_struct(self, _name: &'static str, len: usize) -> Result<Self::SerializeStruct, S::Error> {
        Ok(StructFields(self.inner.serialize_struct_variant(self.name, self.index, self.variant, len)?))
    }

    not_a_struct!(
        serialize_bool(bool),
        serialize_i8(i8),
        serialize_i16(i16),
        serialize_i32(i32),
        serialize_i64(i64),
        serialize_u8(u8),
        serialize_u16(u16),
        serialize_u32(u32),
        serialize_u64(u64),
        serialize_f32(f32),
        serialize_f64(f64),
        serialize_char(char),
        serialize_str(&str),
        serialize_bytes(&[u8]),
        serialize_none(),
        serialize_unit(),
        serialize_unit_struct(&'static str),
        serialize_unit_variant(&'static str, u32, &'static str),
    );

    fn serialize_some<T: ?Sized + Serialize>(self, _: &T) -> Result<S::Ok, S::Error> {
        Err(ser::Error::custom(format!("{}::{} is written from a struct", self.name, self.variant)))
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(self, _: &'static str, _: &T) -> Result<S::Ok, S::Error> {
        Err(ser::Error::custom(format!("{}::{} is written from a struct", self.name, self.variant)))
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<S::Ok, S::Error> {
        Err(ser::Error::custom(format!("{}::{} is written from a struct", self.name, self.variant)))
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<Self::SerializeSeq, S::Error> {
        Err(ser::Error::custom(format!("{}::{} is written from a struct", self.name, self.variant)))
    }
    fn serialize_tuple(self, _: usize) -> Result<Self::SerializeTuple, S::Error> {
        Err(ser::Error::custom(format!("{}::{} is written from a struct", self.name, self.variant)))
    }
    fn serialize_tuple_struct(self, _: &'static str, _: usize) -> Result<Self::SerializeTupleStruct, S::Error> {
        Err(ser::Error::custom(format!("{}::{} is written from a struct", self.name, self.variant)))
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleVariant, S::Error> {
        Err(ser::Error::custom(format!("{}::{} is written from a struct", self.name, self.variant)))
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Self::SerializeMap, S::Error> {
        Err(ser::Error::custom(format!("{}::{} is written from a struct", self.name, self.variant)))
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStructVariant, S::Error> {
        Err(ser::Error::custom(format!("{}::{} is written from a struct", self.name, self.variant)))
    }
}

/// Reads a struct variant's fields (a map, or a sequence in field order) into `T` with `T`'s
/// own derived `Deserialize`.
pub struct Fields<T> {
    /// `Enum::Variant`, for "expected struct variant ..." messages.
    expecting: &'static str,
    marker: PhantomData<T>,
}

impl<T> Fields<T> {
    /// The fields of the struct variant `expecting` (`ControllerSpec::PI`).
    pub fn of(expecting: &'static str) -> Fields<T> {
        Fields { expecting, marker: PhantomData }
    }
}

impl<'de, T: de::Deserialize<'de>> Visitor<'de> for Fields<T> {
    type Value = T;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "struct variant {}", self.expecting)
    }
    fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<T, A::Error> {
        T::deserialize(MapAccessDeserializer::new(map))
    }
    fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<T, A::Error> {
        T::deserialize(SeqAccessDeserializer::new(seq))
    }
}

/// Reads an enum's variant name, one of `names` (an unknown one is serde's
/// `unknown variant` error, as a derived enum gives).
pub struct VariantName(pub &'static [&'static str]);

impl<'de> DeserializeSeed<'de> for VariantName {
    type Value = &'static str;
    fn deserialize<D: de::Deserializer<'de>>(self, deserializer: D) -> Result<&'static str, D::Error> {
        deserializer.deserialize_identifier(self)
    }
}

impl<'de> Visitor<'de> for VariantName {
    type Value = &'static str;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("variant identifier")
    }
    fn visit_str<E: de::Error>(self, value: &str) -> Result<&'static str, E> {
        self.0.iter().copied().find(|name| *name == value).ok_or_else(|| E::unknown_variant(value, self.0))
    }
    fn visit_bytes<E: de::Error>(self, value: &[u8]) -> Result<&'static str, E> {
        match std::str::from_utf8(value) {
            Ok(text) => self.visit_str(text),
            Err(_) => Err(E::invalid_value(de::Unexpected::Bytes(value), &self)),
        }
    }
    fn visit_u64<E: de::Error>(self, value: u64) -> Result<&'static str, E> {
        usize::try_from(value)
            .ok()
            .and_then(|i| self.0.get(i).copied())
            .ok_or_else(|| E::invalid_value(de::Unexpected::Unsigned(value), &"a variant index"))
    }
}
