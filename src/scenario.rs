//! Scenario files (`models/*.toml`): parsed with serde, validated once into typed structs.
