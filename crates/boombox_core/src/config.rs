//! The one configuration convention every Boombox config follows, so that `boomboxd.toml` can
//! compose them: serde structs with `deny_unknown_fields`, read with [`Config::from_toml`] (parse,
//! then [`Config::validate`]), written with [`Config::to_toml`].

use serde::Serialize;
use serde::de::DeserializeOwned;

/// A TOML text that could not be read or written as a configuration.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum TomlError {
    /// The text is not valid TOML for the config (syntax, a wrong type, an unknown field).
    #[error("invalid TOML for {config}: {message}")]
    Parse {
        /// The config type being read.
        config: &'static str,
        /// The TOML parser's message, with the line and the field.
        message: String,
    },
    /// The config could not be written as TOML (a value TOML cannot hold).
    #[error("{config} cannot be written as TOML: {message}")]
    Write {
        /// The config type being written.
        config: &'static str,
        /// The TOML writer's message.
        message: String,
    },
}

/// A configuration: serde (unknown fields refused, missing ones defaulted), TOML in and out, and
/// a `validate` that checks every value. Each crate's configs implement it with that crate's
/// error type, which must be able to carry a [`TomlError`].
pub trait Config: Serialize + DeserializeOwned {
    /// The crate's error type.
    type Error: From<TomlError>;

    /// The name used in messages ("FeatureConfig", "BoxConfig", ...).
    const NAME: &'static str;

    /// Checks every value; the error names the field (a dotted path for nested configs) with the
    /// expected and the actual value.
    fn validate(&self) -> Result<(), Self::Error>;

    /// Parses TOML (unknown fields are an error, missing fields take their defaults) and
    /// validates the result.
    fn from_toml(text: &str) -> Result<Self, Self::Error> {
        let config: Self =
            toml::from_str(text).map_err(|e| TomlError::Parse { config: Self::NAME, message: e.to_string() })?;
        config.validate()?;
        Ok(config)
    }

    /// The config as TOML text, which [`Config::from_toml`] reads back to an equal config.
    fn to_toml(&self) -> Result<String, Self::Error> {
        toml::to_string(self).map_err(|e| TomlError::Write { config: Self::NAME, message: e.to_string() }.into())
    }
}
