// The JSON shapes the dashboard reads, as docs/api-contract.md defines them. Every field that a
// route may omit (an older server without the drift and suit routes) is optional, so the views
// check.

export type Vec3 = [number, number, number];
export type Mat3 = [Vec3, Vec3, Vec3];

export interface Coverage {
  fraction: number;
  cells?: number;
  empty_cells?: number[];
  cell_counts?: number[];
  direction_eigenvalues?: Vec3;
  // Unit vectors of the cell centres, in cell index order, when the server sends them.
  cell_centres?: Vec3[];
  cell_centers?: Vec3[];
}

export interface Uncertainty {
  offset_std?: Vec3;
  radii_std?: Vec3;
  field_std?: number;
  offset_cov?: Mat3;
}

// The alignment figures a history item, the device listing's `current` and a drift series point
// carry (a subset of Alignment under the same names).
export interface AlignmentSummary {
  axis_map: string;
  identified: boolean;
  misalignment_deg?: number;
  misalignment_std_deg?: number;
  misalignment_angles_deg?: Vec3;
  misalignment_angles_std_deg?: Vec3;
  dip_deg?: number;
  dip_std_deg?: number;
  heading_std_deg?: number;
}

// calibration.alignment (docs/alignment.md "Output fields"): present when the batch carried
// accelerometer samples. Angles in degrees, σ are 1σ.
export interface Alignment extends AlignmentSummary {
  matrix?: Mat3;
  axis_map_matrix?: Mat3;
  handedness?: string;
  dip_residual_deg?: number;
  axis_map_dip_residual_deg?: number;
  heading_std_alignment_deg?: number;
  heading_std_magnetometer_deg?: number;
  samples?: number;
  static_samples?: number;
  samples_used?: number;
  rejected?: number[];
  // One entry per input sample: its dip minus dip_deg; null for samples that are not quasi-static.
  dip_residuals_deg?: (number | null)[];
  map_contrast?: number;
  rotation_spread_deg?: number;
  reasons?: string[];
  notes?: string[];
}

// GET …/drift `alignment`: one quantity's series judged from session to session.
export interface AlignmentQuantity {
  count: number;
  scatter?: Scatter;
  newest_deg?: number;
  reference_deg?: number;
  change_deg?: number;
  mahalanobis_squared?: number;
  step_bound?: number;
  step?: boolean;
  slope_deg_per_day?: number | null;
  trend?: boolean;
}

export interface DriftAlignment {
  count: number;
  axis_map: string;
  axis_map_changed?: boolean;
  previous_axis_map?: string | null;
  remounted?: boolean;
  environment_changed?: boolean;
  drifting?: boolean;
  verdict?: string;
  misalignment?: AlignmentQuantity;
  dip?: AlignmentQuantity;
}

export interface Calibration {
  model: string;
  requested_model?: string;
  model_reason?: string;
  unit?: string;
  offset: Vec3;
  soft_iron: Mat3;
  field_strength: number;
  radii?: Vec3;
  axes?: Mat3;
  rmse: number;
  rmse_pct?: number;
  uncertainty?: Uncertainty;
  coverage?: Coverage;
  samples?: number;
  samples_used?: number;
  outliers?: number[];
  accepted: boolean;
  reasons?: string[];
  notes?: string[];
  alignment?: Alignment;
}

export interface DriftSummary {
  verdict: string;
  reason?: string;
  mahalanobis?: number;
}

export interface BatchResponse {
  batch_id: number;
  device_id: string;
  recorded_at?: string;
  created_at?: string;
  calibration: Calibration;
  current?: boolean;
  drift?: DriftSummary | null;
}

export interface CalibrationFetch {
  device_id: string;
  batch_id: number;
  recorded_at?: string;
  created_at?: string;
  temperature_c?: number | null;
  age_seconds?: number;
  calibration: Calibration;
}

export interface HistoryItem {
  batch_id: number;
  recorded_at?: string;
  created_at?: string;
  accepted: boolean;
  model?: string;
  rmse?: number;
  reasons?: string[];
  temperature_c?: number | null;
  offset?: Vec3;
  radii?: Vec3;
  field_strength?: number;
  unit?: string;
  alignment?: AlignmentSummary;
}

export interface DeviceSummary {
  device_id: string;
  batches?: number;
  accepted_batches?: number;
  last_upload?: string | null;
  current?: {
    batch_id: number;
    recorded_at?: string;
    rmse?: number;
    model?: string;
    offset?: Vec3;
    offset_std?: Vec3;
    field_strength?: number;
    rmse_pct?: number;
    unit?: string;
    accepted?: boolean;
    alignment?: AlignmentSummary | null;  // present when the batch carried accelerometer samples
  } | null;
}

export interface DriftPoint {
  batch_id: number;
  recorded_at?: string;
  offset: Vec3;
  radii: Vec3;
  field_strength?: number;
  rmse?: number;
  temperature_c?: number | null;
  offset_std?: Vec3;
  radii_std?: Vec3;
  alignment?: AlignmentSummary;
}

export interface Scatter {
  tau: number;
  prior_tau?: number;
  history_tau?: number | null;
  dof?: number;
}

// GET /v1/devices/{id}/thermal: offset(T) = Σₖ coefficients[k]·(T − reference_c)ᵏ per axis.
export interface Thermal {
  device_id?: string;
  identified: boolean;
  reason: string;
  unit?: string;
  order: number;
  reference_c: number;
  coefficients: Vec3[];
  coefficients_std: Vec3[];
  coefficient_cov?: number[][];  // per axis, (order+1)² row-major
  range_c: [number, number];
  calibrations: number;
  residual_rms?: Vec3;
  scatter?: Scatter;
}

export interface Drift {
  device_id: string;
  count: number;
  unit?: string;
  series: DriftPoint[];
  repeatability?: { offset_rmse?: Vec3; radii_rmse?: Vec3; field_rmse?: number;
    offset_total_std?: Vec3; radii_total_std?: Vec3 } | null;
  latest_change?: { offset_delta?: Vec3; mahalanobis?: number; radii_delta?: Vec3 } | null;
  scatter?: { offset?: Scatter; radii?: Scatter; field?: Scatter };
  left_out_units?: number;
  left_out_temperature?: number;
  thermally_compensated?: boolean;
  thermal?: Thermal | null;
  verdict: string;
  reason?: string;
  stale?: boolean;
  stale_reasons?: string[];
  alignment?: DriftAlignment | null;
}

export interface SuitMember {
  device_id: string;
  name?: string | null;
  ready: boolean;
  calibration?: Calibration | null;
  reason?: string | null;
  batch_id?: number | null;
  recorded_at?: string | null;
}

export interface SuitCalibration {
  suit_id: string;
  ready: boolean;
  devices: SuitMember[];
  not_ready?: { device_id: string; reason: string }[];
}

export interface Problem {
  type?: string;
  title?: string;
  status?: number;
  detail?: string;
  instance?: string;
  request_id?: string;
}
