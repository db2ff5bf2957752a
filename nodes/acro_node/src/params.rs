//! Node parameters from a launch file section (TOML), exposed over ROS 2's
//! parameter services so `ros2 param list/get` sees them.

use ros2_client::ParameterValue;

#[derive(Debug, thiserror::Error)]
pub enum ParamError {
    #[error("parameter '{name}': {reason}")]
    Invalid { name: String, reason: String },
}

/// A node's parameters, in the order the launch file gave them.
#[derive(Debug, Clone, Default)]
pub struct Params {
    values: Vec<(String, ParameterValue)>,
}

impl Params {
    /// From a TOML table; nested tables become dotted names (`a.b`), as ROS 2
    /// YAML parameter files flatten them.
    pub fn from_toml(table: &toml::Table) -> Result<Params, ParamError> {
        let mut values = Vec::new();
        flatten("", table, &mut values)?;
        Ok(Params { values })
    }

    pub fn set(&mut self, name: &str, value: ParameterValue) {
        match self.values.iter_mut().find(|(n, _)| n == name) {
            Some(slot) => slot.1 = value,
            None => self.values.push((name.to_string(), value)),
        }
    }

    pub fn get(&self, name: &str) -> Option<&ParameterValue> {
        self.values.iter().find(|(n, _)| n == name).map(|(_, v)| v)
    }

    pub fn iter(&self) -> impl Iterator<Item = &(String, ParameterValue)> {
        self.values.iter()
    }
}

fn flatten(prefix: &str, table: &toml::Table, out: &mut Vec<(String, ParameterValue)>) -> Result<(), ParamError> {
    for (key, value) in table {
        let name = if prefix.is_empty() { key.clone() } else { format!("{prefix}.{key}") };
        if let toml::Value::Table(inner) = value {
            flatten(&name, inner, out)?;
        } else {
            out.push((name.clone(), to_parameter(&name, value)?));
        }
    }
    Ok(())
}

fn to_parameter(name: &str, value: &toml::Value) -> Result<ParameterValue, ParamError> {
    let invalid = |reason: &str| ParamError::Invalid { name: name.to_string(), reason: reason.to_string() };
    Ok(match value {
        toml::Value::Boolean(b) => ParameterValue::Boolean(*b),
        toml::Value::Integer(i) => ParameterValue::Integer(*i),
        toml::Value::Float(f) => ParameterValue::Double(*f),
        toml::Value::String(s) => ParameterValue::String(s.clone()),
        toml::Value::Datetime(d) => ParameterValue::String(d.to_string()),
        toml::Value::Array(items) if items.is_empty() => ParameterValue::StringArray(Vec::new()),
        toml::Value::Array(items) => {
            let all = |pred: fn(&toml::Value) -> bool| items.iter().all(pred);
            if all(|v| v.is_bool()) {
                ParameterValue::BooleanArray(items.iter().filter_map(|v| v.as_bool()).collect())
            } else if all(|v| v.is_integer()) {
                ParameterValue::IntegerArray(items.iter().filter_map(|v| v.as_integer()).collect())
            } else if all(|v| v.is_float() || v.is_integer()) {
                ParameterValue::DoubleArray(items.iter().filter_map(|v| v.as_float().or(v.as_integer().map(|i| i as f64))).collect())
            } else if all(|v| v.is_str()) {
                ParameterValue::StringArray(items.iter().filter_map(|v| v.as_str().map(str::to_string)).collect())
            } else {
                return Err(invalid("arrays must hold one type (bool, integer, float or string)"));
            }
        }
        toml::Value::Table(_) => return Err(invalid("nested table where a value was expected")),
    })
}

/// A node's configuration as its declared, typed ROS 2 parameters: every
/// key of the config (dotted for nested tables) is a parameter of the
/// config's type, and nothing else is (but `use_sim_time`, ROS's own).
/// `given` (from `-p` or a launch file's `params`) overrides those keys; an
/// unknown name or a value of another type is refused, naming both, as an
/// unknown config key is. Returns the config with the overrides and every
/// declared parameter with its value, for the parameter services. (Keys a
/// config leaves unset, like an optional course file, are set in the file.)
pub fn apply_to_config<C: serde::Serialize + serde::de::DeserializeOwned>(config: &C, given: &Params) -> Result<(C, Params), ParamError> {
    let invalid = |name: &str, reason: String| ParamError::Invalid { name: name.to_string(), reason };
    let mut table = toml::Table::try_from(config).map_err(|e| invalid("", format!("the config does not serialise: {e}")))?;
    let mut declared = Vec::new();
    flatten_lenient("", &table, &mut declared);
    for (name, value) in &given.values {
        if name == "use_sim_time" {
            continue;
        }
        let Some((_, current)) = declared.iter().find(|(n, _)| n == name) else {
            let names: Vec<&str> = declared.iter().map(|(n, _)| n.as_str()).collect();
            return Err(invalid(name, format!("is not a parameter of this node (it declares: {}, use_sim_time)", names.join(", "))));
        };
        let typed = typed_value(current, value).ok_or_else(|| invalid(name, format!("is {}, given {}", kind(current), parameter_kind(value))))?;
        set_path(&mut table, name, typed);
    }
    let config: C = toml::Value::Table(table.clone()).try_into().map_err(|e| invalid("", format!("{e}")))?;
    let mut out = Vec::new();
    flatten_lenient("", &table, &mut out);
    let values = out.iter().filter_map(|(n, v)| to_parameter(n, v).ok().map(|p| (n.clone(), p))).collect();
    Ok((config, Params { values }))
}

fn flatten_lenient(prefix: &str, table: &toml::Table, out: &mut Vec<(String, toml::Value)>) {
    for (key, value) in table {
        let name = if prefix.is_empty() { key.clone() } else { format!("{prefix}.{key}") };
        match value {
            toml::Value::Table(inner) => flatten_lenient(&name, inner, out),
            v => out.push((name, v.clone())),
        }
    }
}

fn set_path(table: &mut toml::Table, name: &str, value: toml::Value) {
    let mut parts: Vec<&str> = name.split('.').collect();
    let last = parts.pop().expect("a name has a part");
    let mut at = table;
    for p in parts {
        at = at.entry(p).or_insert_with(|| toml::Value::Table(toml::Table::new())).as_table_mut().expect("declared path is a table");
    }
    at.insert(last.to_string(), value);
}

fn kind(v: &toml::Value) -> &'static str {
    match v {
        toml::Value::Boolean(_) => "a boolean",
        toml::Value::Integer(_) => "an integer",
        toml::Value::Float(_) => "a double",
        toml::Value::String(_) => "a string",
        toml::Value::Array(_) => "an array",
        _ => "a value of another kind",
    }
}

fn parameter_kind(v: &ParameterValue) -> String {
    match v {
        ParameterValue::Boolean(b) => format!("the boolean {b}"),
        ParameterValue::Integer(i) => format!("the integer {i}"),
        ParameterValue::Double(d) => format!("the double {d}"),
        ParameterValue::String(s) => format!("the string '{s}'"),
        other => format!("{other:?}"),
    }
}

/// `given` as a TOML value of `current`'s type, if it is one (an integer
/// passes for a double).
fn typed_value(current: &toml::Value, given: &ParameterValue) -> Option<toml::Value> {
    use toml::Value as V;
    Some(match (current, given) {
        (V::Boolean(_), ParameterValue::Boolean(b)) => V::Boolean(*b),
        (V::Integer(_), ParameterValue::Integer(i)) => V::Integer(*i),
        (V::Float(_), ParameterValue::Double(d)) => V::Float(*d),
        (V::Float(_), ParameterValue::Integer(i)) => V::Float(*i as f64),
        (V::String(_), ParameterValue::String(s)) => V::String(s.clone()),
        (V::Array(_), ParameterValue::StringArray(a)) => V::Array(a.iter().cloned().map(V::String).collect()),
        (V::Array(_), ParameterValue::DoubleArray(a)) => V::Array(a.iter().map(|d| V::Float(*d)).collect()),
        (V::Array(_), ParameterValue::IntegerArray(a)) => V::Array(a.iter().map(|i| V::Integer(*i)).collect()),
        (V::Array(_), ParameterValue::BooleanArray(a)) => V::Array(a.iter().map(|b| V::Boolean(*b)).collect()),
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn toml_section_becomes_ros_parameters() {
        let table: toml::Table = toml::from_str("rate = 200\nseed = 7\nnoise = 0.5\nnames = ['a', 'b']\n[pd]\nkp = 80.0").unwrap();
        let params = Params::from_toml(&table).unwrap();
        assert_eq!(params.get("rate"), Some(&ParameterValue::Integer(200)));
        assert_eq!(params.get("noise"), Some(&ParameterValue::Double(0.5)));
        assert_eq!(params.get("pd.kp"), Some(&ParameterValue::Double(80.0)));
        assert_eq!(params.get("names"), Some(&ParameterValue::StringArray(vec!["a".into(), "b".into()])));
        let mixed: toml::Table = toml::from_str("bad = [1, 'x']").unwrap();
        let err = Params::from_toml(&mixed).unwrap_err().to_string();
        assert!(err.contains("'bad'"), "{err}");
    }
}

#[cfg(test)]
mod typed_tests {
    use super::*;

    #[derive(Debug, PartialEq, serde::Serialize, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Config {
        rate: f64,
        mode: String,
        inner: Inner,
    }
    #[derive(Debug, PartialEq, serde::Serialize, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Inner {
        count: i64,
    }

    fn given(pairs: &[(&str, ParameterValue)]) -> Params {
        let mut p = Params::default();
        for (n, v) in pairs {
            p.set(n, v.clone());
        }
        p
    }

    #[test]
    fn parameters_are_the_configs_keys_typed_and_nothing_else() {
        let config = Config { rate: 50.0, mode: "periodic".into(), inner: Inner { count: 3 } };
        let (changed, declared) = apply_to_config(&config, &given(&[("rate", ParameterValue::Integer(20)), ("inner.count", ParameterValue::Integer(5))])).unwrap();
        assert_eq!(changed, Config { rate: 20.0, mode: "periodic".into(), inner: Inner { count: 5 } });
        assert_eq!(declared.get("inner.count"), Some(&ParameterValue::Integer(5)));
        assert_eq!(declared.get("mode"), Some(&ParameterValue::String("periodic".into())));
        let unknown = apply_to_config(&config, &given(&[("rat", ParameterValue::Double(1.0))])).unwrap_err().to_string();
        assert!(unknown.contains("'rat'") && unknown.contains("declares: inner.count, mode, rate"), "{unknown}");
        let wrong = apply_to_config(&config, &given(&[("rate", ParameterValue::String("fast".into()))])).unwrap_err().to_string();
        assert!(wrong.contains("'rate': is a double, given the string 'fast'"), "{wrong}");
        apply_to_config(&config, &given(&[("use_sim_time", ParameterValue::Boolean(true))])).unwrap();
    }
}
