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
        description: cells per axis of the [0,1]^3 grid; a list runs every case on each grid (a convergence study)
        type: [integer, array]
        minimum: 16          # (minimum/maximum apply to a number, items to a list)
        maximum: 512
        minItems: 1
        uniqueItems: true
        items:
          type: integer
          minimum: 16
          maximum: 512
    required: [n]
  sweep:
    description: target reduced volumes (eq 28) of each shape family; the cases are every (family, tau) pair
    type: object
    additionalProperties: false
    patternProperties:
      "^(oblate|prolate|dumbbell|discocyte|stomatocyte)$":
        type: array
        minItems: 0
        uniqueItems: true
        items:
          type: number
          exclusiveMinimum: 0.0
          maximum: 1.0
  cases:
    description: explicit shapes (e.g. the paper's), by case name; run in addition to the sweep
    type: object
    additionalProperties:
      type: object
      required: [shape]
      properties:
        shape:
          enum: [ellipsoid, dumbbell]
      additionalProperties:
        type: number
        exclusiveMinimum: 0.0
  shape:
    type: object
    additionalProperties: false
    properties:
      equivalent_radius:
        description: radius R0 of the sphere with the membrane's area, S = 4 pi R0^2 (box units)
        type: number
        exclusiveMinimum: 0.0
        maximum: 0.5
      family_radius:
        description: equivalent radius R0 of one family's cases, overriding equivalent_radius (e.g. a larger R0 for the thin-centred discocytes and narrow-mouthed stomatocytes)
        type: object
        additionalProperties: false
        patternProperties:
          "^(oblate|prolate|dumbbell|discocyte|stomatocyte)$":
            type: number
            exclusiveMinimum: 0.0
            maximum: 0.5
      perturbation:
        description: off-axisymmetric start of a revolved family (vesiflow.model.shapes.discocyte) - its zero set displaced along the normal by amplitude * R0 * (rho/rho_max)^mode * cos(mode theta + theta0), theta0 drawn from numpy default_rng(seed)
        type: object
        additionalProperties: false
        patternProperties:
          "^(discocyte|stomatocyte)$":
            type: object
            additionalProperties: false
            properties:
              amplitude:
                description: largest normal displacement on the membrane, as a fraction of R0
                type: number
                minimum: 0.0
                exclusiveMaximum: 0.2
              mode:
                description: azimuthal wavenumber m of the displacement
                type: integer
                minimum: 1
                maximum: 16
              seed:
                description: seed of the phase theta0 (numpy.random.default_rng)
                type: integer
                minimum: 0
    default: {}
  model:
    description: physical parameters of the model (paper section 3.1); defaults are the paper's
    type: object
    additionalProperties: false
    properties:
      Re:
        description: Reynolds number (inertia; viscosity is 1)
        type: number
        exclusiveMinimum: 0.0
      We:
        description: Weissenberg number of the area elasticity (forces enter as F_e/We)
        type: number
        exclusiveMinimum: 0.0
      Wc:
        description: bending number (forces enter as F_c/Wc)
        type: number
        exclusiveMinimum: 0.0
      alpha:
        description: bending modulus of A(H) = alpha (H - c0)^2
        type: number
        exclusiveMinimum: 0.0
      lam:
        description: elastic modulus of E'(r) = lam (r - 1)
        type: number
        minimum: 0.0
      c0:
        description: spontaneous curvature
        type: number
      eps_cells:
        description: delta half-width in cells (epsilon = eps_cells * dx)
        type: number
        minimum: 0.5
        maximum: 4.0
      delta_form:
        description: regularised delta
        enum: [renormalised, eq21]
      elastic_form:
        description: elastic force discretisation
        enum: [variational, paper]
      elastic_r0_transport:
        description: variational elastic force only - add the transport of r0 (eta (W - s W') D r0), the exact gradient with phi and r0 transported; false (default) = r0 held fixed (docs/validation.md, session 16)
        enum: [false, true]
      bending_form:
        description: bending force discretisation (eq27 = the paper's; variational = exact variation of the discrete energy)
        enum: [eq27, eq2, variational]
      transport_scheme:
        description: time integrator of the WENO5 transport of phi and r0 (euler = the paper's; ssp-rk3 = three stages, velocity frozen; ab2 = second-order Adams-Bashforth on the transport tendency, the coupled step second order)
        enum: [euler, ssp-rk3, ab2]
      weno_weights:
        description: nonlinear weights of the WENO5 transport (js = Jiang-Shu, the paper's; z = WENO-Z, Borges et al. 2008)
        enum: [js, z]
      filter_order:
        description: order 2p of the low-pass filter of phi and r0 after each transport step (vesiflow.numerics.filtering; 0 = none, the paper's scheme, default)
        enum: [0, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24]
      filter_time:
        description: time scale of that filter; each step applies it with strength min(1, dt / filter_time)
        type: number
        exclusiveMinimum: 0.0
      redistance_every:
        description: every this many steps phi becomes the signed distance of its zero set, the stretch carried into r0 (vesiflow.numerics.redistance; needs elastic_form variational); 0 = never, the paper's scheme (default)
        type: integer
        minimum: 0
      redistance_spread:
        description: with redistance_every, apply each redistancing's correction in redistance_every equal parts over the following steps instead of at once (false = at once, default)
        enum: [false, true]
      redistance_tolerance:
        description: with redistance_every, redistance at a check only when the band's max | |grad phi| - 1 | exceeds its value after the last redistancing by more than this (null = at every check, default)
        type: [number, "null"]
        minimum: 0.0
      boundary:
        description: velocity boundary condition
        enum: [wall, periodic]
      time_stepping:
        description: membrane-force time stepping (explicit = the paper's scheme; stabilised = implicit stabiliser, large dt)
        enum: [explicit, stabilised]
      stabiliser_bending:
        description: bending stabiliser coefficient (s5 = value * alpha / Wc); stabilised stepping only
        type: number
        minimum: 0.0
      stabiliser_stretching:
        description: stretching stabiliser coefficient (s3 = value * lam / We); stabilised stepping only
        type: number
        minimum: 0.0
      net_force:
        description: removed = subtract the resultant of the membrane force, spread along the membrane (internal forces push with zero net force); kept = the discrete force as it is
        enum: [removed, kept]
      area_constraint:
        description: stiffness of the optional global area constraint (0 = off)
        type: number
        minimum: 0.0
      area_gradient:
        description: direction of the area-constraint force; shape = H delta n (default), variational = the exact gradient of the discrete area it holds (vesiflow.numerics.forces.area_gradient)
        enum: [shape, variational]
      constraint_area:
        description: the area the constraint holds; regularised = int delta_eps with the forces' |grad phi| (default), corrected = the measured area vesiflow.numerics.integrals.area (fourth-order |grad phi|, less m2 eps^2 int G; the diagnostics' area) by a bias re-measured every 25 steps
        enum: [regularised, corrected]
      force_balance:
        description: how the normal forces reach the fluid - cells (the cell-centred force density averaged onto the faces, default) or faces (the normal stress extended from the zero set along the normals, times the MAC face gradient of H_eps - the balanced-force form; experimental)
        enum: [cells, faces]
      # speed (issue 19)
      constraint_response_tol:
        description: stabilised stepping with an area constraint - the fluid response to the area gradient is reused while the gradient and dt change by at most this relative amount (0 - solved every step)
        type: number
        minimum: 0.0
        exclusiveMaximum: 1.0
      # timeacc (issue 18)
      stabiliser_symbol:
        description: stabilised stepping only - isotropic = damp every wavenumber (default); selective = only above the wavenumbers at which the explicit step of that dt is stable (vesiflow.model.stepping.stabiliser_cut)
        enum: [isotropic, selective]
      stabiliser_margin:
        description: selective symbol only - the cuts are where dt reaches this fraction of the explicit limit of that wavenumber
        type: number
        exclusiveMinimum: 0.0
        maximum: 1.0
      semi_implicit:
        description: stabilised stepping only, experimental (raises the energy of the default sweep's cases) - evaluate the bending force on the predicted level set G phi (vesiflow.numerics.semi_implicit, after Cottet and Maitre 2016) instead of damping it with the volume term (whose bending coefficient is then 0); needs elastic_form variational
        enum: [false, true]
      semi_implicit_bending:
        description: semi_implicit only - factor on the predictor's model bending rate
        type: number
        exclusiveMinimum: 0.0
      semi_implicit_stretching:
        description: semi_implicit only - factor on the model rate with which the stretch is predicted too (0 - not predicted, the default)
        type: number
        minimum: 0.0
  run:
    description: time stepping and output of each run
    type: object
    additionalProperties: false
    properties:
      t_end:
        description: end time
        type: number
        exclusiveMinimum: 0.0
      dt:
        description: fixed time step (omit for the largest stable step)
        type: number
        exclusiveMinimum: 0.0
      dt_gain:
        description: stabilised stepping only - the step limit is dt_gain times the explicit bending limit (before the CFL)
        type: number
        minimum: 1.0
      time_accuracy:
        description: bound the step by dt * (estimated shape-scale relaxation rate) <= this (null = no bound, the step is the gain's; vesiflow.model.stepping.shape_rate)
        type: [number, "null"]
        exclusiveMinimum: 0.0
      dt_safety:
        description: safety factor on the stability limits
        type: number
        exclusiveMinimum: 0.0
        maximum: 1.0
      cfl:
        description: advective CFL number
        type: number
        exclusiveMinimum: 0.0
        maximum: 1.0
      output_interval:
        description: time between phi/pressure snapshots (omit for the first and last only)
        type: number
        exclusiveMinimum: 0.0
      diagnostics_every:
        description: steps between diagnostics records
        type: integer
        minimum: 1
      max_steps:
        description: stop after this many steps
        type: integer
        minimum: 1
      checkpoint_every_steps:
        description: steps between checkpoints (omit to checkpoint by wall time only)
        type: integer
        minimum: 1
      checkpoint_every_seconds:
        description: wall-clock seconds between checkpoints
        type: number
        exclusiveMinimum: 0.0
      equilibrium_tol:
        description: stop when |dE/dt|/E falls below this
        type: number
        exclusiveMinimum: 0.0
      stationary_window:
        description: stop as stationary when, over this window of time, max|u| < stationary_velocity and e and tau change by less than stationary_rate per unit time (null or omitted for no such stop; t_end is then the only time limit; a config file read after config/config.yaml must set null to switch off the default's stop)
        type: [number, "null"]
        exclusiveMinimum: 0.0
      stationary_velocity:
        description: the max|u| bound of the stationarity stop
        type: number
        exclusiveMinimum: 0.0
      stationary_rate:
        description: the bound on (max - min)/(e window) of e and (max - min)/window of tau of the stationarity stop
        type: number
        exclusiveMinimum: 0.0
      pinch_cells:
        description: stop when the thinnest part of the vesicle or the narrowest gap between two sheets is below this many cells (0 = never); a change of topology always stops
        type: number
        minimum: 0.0
  family_run:
    description: per shape family, keys of the run section that override it for that family's cases (e.g. stomatocyte {time_accuracy null} - equilibrium-sized steps for a family whose physical transient outlasts t_end)
    type: object
    additionalProperties: false
    patternProperties:
      "^(oblate|prolate|dumbbell|discocyte|stomatocyte)$":
        $ref: "#/properties/run"
  reference:
    description: the axisymmetric reference branches (results/reference.nc)
    type: object
    additionalProperties: false
    properties:
      taus:
        description: reduced volumes of the branch table (default 0.50, 0.51, ..., 1.00); the sweep interpolates it with a quintic spline, so each case's final tau needs 6 of them in a row around it
        type: array
        minItems: 6
        uniqueItems: true
        items:
          type: number
          exclusiveMinimum: 0.0
          maximum: 1.0
      branches:
        description: the branches to trace (default all three); the sweep compares oblates with the oblate branch and prolates and dumbbells with the prolate branch
        type: array
        minItems: 1
        uniqueItems: true
        items:
          enum: [prolate, oblate, stomatocyte]
required: [grid]
anyOf:
  - required: [sweep]
  - required: [cases]
