//! Enums with one name per variant, written once: in files (serde), on the command line (the
//! CLI builds its value parsers from [`Named::ALL`]) and in reports. [`named!`](crate::named)
//! declares such an enum.

/// A name that is none of an enum's.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} '{got}': expected one of {expected}")]
pub struct UnknownName {
    /// What the names name, e.g. "preset".
    pub what: &'static str,
    /// The name given.
    pub got: String,
    /// The names known, comma-separated.
    pub expected: String,
}

/// An enum whose variants each have one name.
pub trait Named: Copy + PartialEq + Sized + 'static {
    /// What the names name, e.g. "preset" (for error messages).
    const WHAT: &'static str;
    /// Every variant, in declaration order.
    const ALL: &'static [Self];
    /// The variant's name.
    fn name(self) -> &'static str;
    /// The variant called `s`.
    fn parse(s: &str) -> Result<Self, UnknownName> {
        Self::ALL
            .iter()
            .copied()
            .find(|v| v.name() == s)
            .ok_or_else(|| UnknownName {
                what: Self::WHAT,
                got: s.to_string(),
                expected: Self::ALL
                    .iter()
                    .map(|v| v.name())
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }
}

#[doc(hidden)]
pub use serde as __serde;

/// Declare an enum whose variants have one name each:
///
/// ```
/// tossnet_sim::named! {
///     /// A colour.
///     pub enum Colour as "colour" {
///         /// Red.
///         Red = "red",
///         /// Dark green.
///         DarkGreen = "dark-green",
///     }
/// }
/// use tossnet_sim::names::Named;
/// assert_eq!(Colour::parse("dark-green"), Ok(Colour::DarkGreen));
/// assert_eq!(serde_json::to_string(&Colour::Red).unwrap(), "\"red\"");
/// assert!(Colour::parse("blue").unwrap_err().to_string().contains("red, dark-green"));
/// ```
///
/// It derives `Clone, Copy, Debug, PartialEq, Eq, Hash` and implements [`Named`],
/// `Display`, `FromStr` and serde by name.
#[macro_export]
macro_rules! named {
    ($(#[$meta:meta])* $vis:vis enum $E:ident as $what:literal {
        $($(#[$vmeta:meta])* $V:ident = $name:literal),* $(,)?
    }) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        $vis enum $E {
            $($(#[$vmeta])* $V),*
        }

        impl $crate::names::Named for $E {
            const WHAT: &'static str = $what;
            const ALL: &'static [Self] = &[$(Self::$V),*];
            fn name(self) -> &'static str {
                match self {
                    $(Self::$V => $name),*
                }
            }
        }

        impl $E {
            /// The variant's name (in files, on the command line, in reports).
            pub fn name(&self) -> &'static str {
                <Self as $crate::names::Named>::name(*self)
            }
            /// The variant called `s`.
            pub fn parse(s: &str) -> Result<Self, $crate::names::UnknownName> {
                <Self as $crate::names::Named>::parse(s)
            }
        }

        impl ::std::fmt::Display for $E {
            fn fmt(&self, f: &mut ::std::fmt::Formatter<'_>) -> ::std::fmt::Result {
                f.write_str(self.name())
            }
        }

        impl ::std::str::FromStr for $E {
            type Err = $crate::names::UnknownName;
            fn from_str(s: &str) -> Result<Self, Self::Err> {
                Self::parse(s)
            }
        }

        impl $crate::names::__serde::Serialize for $E {
            fn serialize<S: $crate::names::__serde::Serializer>(
                &self,
                s: S,
            ) -> Result<S::Ok, S::Error> {
                s.serialize_str(self.name())
            }
        }

        impl<'de> $crate::names::__serde::Deserialize<'de> for $E {
            fn deserialize<D: $crate::names::__serde::Deserializer<'de>>(
                d: D,
            ) -> Result<Self, D::Error> {
                let s = <String as $crate::names::__serde::Deserialize>::deserialize(d)?;
                Self::parse(&s).map_err(<D::Error as $crate::names::__serde::de::Error>::custom)
            }
        }
    };
}
