$schema: "https://json-schema.org/draft/2020-12/schema"
description: vesiflow sweep configuration (physics only; threads and paths are not configured here)
type: object
additionalProperties: false
properties:
  grid:
    type: object
    additionalProperties: false
    properties:
      n:
        description: cells per axis of the [0,1]^3 grid
        type: integer
        minimum: 16
        maximum: 512
    required: [n]
  sweep:
    description: target reduced volumes (eq 28) of each shape family; the cases are every (family, tau) pair
    type: object
    additionalProperties: false
    minProperties: 1
    patternProperties:
      "^(oblate|prolate|dumbbell)$":
        type: array
        minItems: 1
        uniqueItems: true
        items:
          type: number
          exclusiveMinimum: 0.0
          maximum: 1.0
  shape:
    type: object
    additionalProperties: false
    properties:
      equivalent_radius:
        description: radius R0 of the sphere with the membrane's area, S = 4 pi R0^2 (box units)
        type: number
        exclusiveMinimum: 0.0
        maximum: 0.5
    default: {}
required: [grid, sweep]
