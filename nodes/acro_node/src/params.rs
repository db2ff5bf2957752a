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
                ParameterValue::DoubleArray(
                    items.iter().filter_map(|v| v.as_float().or(v.as_integer().map(|i| i as f64))).collect(),
                )
            } else if all(|v| v.is_str()) {
                ParameterValue::StringArray(items.iter().filter_map(|v| v.as_str().map(str::to_string)).collect())
            } else {
                return Err(invalid("arrays must hold one type (bool, integer, float or string)"));
            }
        }
        toml::Value::Table(_) => return Err(invalid("nested table where a value was expected")),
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
