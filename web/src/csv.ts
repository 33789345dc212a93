// CSV of samples as the server reads it: x,y,z per line, an optional header line, blank lines
// ignored; or, with the header mx,my,mz,ax,ay,az, the magnetometer's three values then the
// accelerometer's on each line. The dashboard parses an upload only to plot it next to the
// server's verdict and to know whether to ask for the accelerometer's sign convention; the server
// remains the judge of what is valid (its 4xx problem is shown verbatim).
import type { Vec3 } from './types';

// The header of a magnetometer + accelerometer file (docs/api-contract.md "Accelerometer samples"),
// names in any case; the server refuses 6 columns without it, so the page never guesses the order.
const ACCEL_HEADER = ['mx', 'my', 'mz', 'ax', 'ay', 'az'];
const ACCEL_COLUMNS = ACCEL_HEADER.length;
const SEPARATORS = /[,;\t ]+/;

export interface ParsedCsv {
  samples: Vec3[];  // the magnetometer's three columns
  skipped: number;  // lines that were not three numbers (header, comments)
}

export function parseCsv(text: string): ParsedCsv {
  const samples: Vec3[] = [];
  let skipped = 0;
  for (const line of text.split(/\r?\n/)) {
    const trimmed = line.trim();
    if (trimmed === '') continue;
    const fields = trimmed.split(SEPARATORS).slice(0, 3).map(Number);
    if (fields.length === 3 && fields.every(Number.isFinite)) {
      samples.push(fields as Vec3);
    } else {
      skipped++;
    }
  }
  return { samples, skipped };
}

// What the accelerometer columns of a file look like, from its first non-blank line (the header,
// if any) and its first line of numbers:
//   'none'      3 columns: magnetometer only, nothing about the accelerometer to say;
//   'header'    the mx,my,mz,ax,ay,az header: magnetometer and accelerometer;
//   'unlabelled' 6 numbers a line without that header (the server refuses it, naming the header).
export type AccelColumns = 'none' | 'header' | 'unlabelled';

export function accelColumns(text: string): AccelColumns {
  const lines = text.split(/\r?\n/).map((l) => l.trim()).filter((l) => l !== '');
  if (lines.length === 0) return 'none';
  const names = lines[0].split(SEPARATORS).map((f) => f.toLowerCase());
  if (names.length === ACCEL_COLUMNS && names.every((f, k) => f === ACCEL_HEADER[k])) return 'header';
  const firstData = lines.find((l) => l.split(SEPARATORS).every((f) => Number.isFinite(Number(f))));
  return firstData !== undefined && firstData.split(SEPARATORS).length === ACCEL_COLUMNS ? 'unlabelled' : 'none';
}
