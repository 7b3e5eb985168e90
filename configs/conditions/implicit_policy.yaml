# The implicit baseline's card (artifacts/implicit_policy): the base policy's conditions and its
# twelve criteria, checked on the implicit policy's one row (it reads no description).
#   python recipes/evaluate_locomotion.py checkpoint=artifacts/implicit_policy/policy.pt \
#       'eval_conditions=[implicit_policy]' criteria=implicit_policy
conditions: [base_policy]
descriptions: [implicit]
criteria: base_policy  # the base policy's card criteria, defined once in base_policy.yaml
