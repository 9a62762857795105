schema_version: 1
name: tiny_arm
# café latin-1
embodiment_kind: other
