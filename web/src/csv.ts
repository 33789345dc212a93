// CSV of samples as the server reads it: x,y,z per line, an optional header line, blank lines
// ignored. The dashboard parses an upload only to plot it next to the server's verdict; the
// server remains the judge of what is valid (its 4xx problem is shown verbatim).
import type { Vec3 } from './types';

export interface ParsedCsv {
  samples: Vec3[];
  skipped: number;  // lines that were not three numbers (header, comments)
}

export function parseCsv(text: string): ParsedCsv {
  const samples: Vec3[] = [];
  let skipped = 0;
  for (const line of text.split(/\r?\n/)) {
    const trimmed = line.trim();
    if (trimmed === '') continue;
    const fields = trimmed.split(/[,;\t ]+/).slice(0, 3).map(Number);
    if (fields.length === 3 && fields.every(Number.isFinite)) {
      samples.push(fields as Vec3);
    } else {
      skipped++;
    }
  }
  return { samples, skipped };
}
