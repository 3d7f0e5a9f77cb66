// Dates for the calendar page: weeks from Monday, local days and times, short English labels.
// The planner's times are naive wall-clock strings ("2025-07-22T14:00:00"), read as written;
// the sessions' are ISO UTC instants, shown in the browser's time zone.

export const WEEKDAYS = ["Monday", "Tuesday", "Wednesday", "Thursday", "Friday", "Saturday", "Sunday"];
const LOCALE = "en-GB";
const pad = (n) => String(n).padStart(2, "0");

/** Local midnight of the Monday of the week holding `date`. */
export function mondayOf(date) {
  const day = new Date(date.getFullYear(), date.getMonth(), date.getDate());
  day.setDate(day.getDate() - ((day.getDay() + 6) % 7));
  return day;
}

/** `date` plus `n` days (local calendar days, whatever the DST change). */
export function addDays(date, n) {
  const moved = new Date(date);
  moved.setDate(moved.getDate() + n);
  return moved;
}

/** "2025-07-22" for a local date. */
export function isoDay(date) {
  return `${date.getFullYear()}-${pad(date.getMonth() + 1)}-${pad(date.getDate())}`;
}

/** "14:00" for a local time. */
export function hhmm(date) {
  return `${pad(date.getHours())}:${pad(date.getMinutes())}`;
}

/** A local date from "2025-07-22" (null for an empty or bad one). */
export function dayFrom(text) {
  const match = /^(\d{4})-(\d{2})-(\d{2})$/.exec(text || "");
  return match ? new Date(Number(match[1]), Number(match[2]) - 1, Number(match[3])) : null;
}

/** The instant of a local day ("2025-07-22") at a local time ("14:00"). */
export function instant(day, time) {
  const date = dayFrom(day);
  const parts = /^(\d{2}):(\d{2})/.exec(time || "");
  if (!date || !parts) return null;
  date.setHours(Number(parts[1]), Number(parts[2]), 0, 0);
  return date;
}

/** "Tue 22 Jul" (with the year when `year`). */
export function dayLabel(date, { year = false } = {}) {
  const options = { weekday: "short", day: "numeric", month: "short", ...(year ? { year: "numeric" } : {}) };
  return date.toLocaleDateString(LOCALE, options).replace(",", "");
}

/** A planner time "2025-07-22T14:00:00" as {day: Date, time: "14:00"}. */
export function wallClock(text) {
  return { day: dayFrom(text.slice(0, 10)), time: text.slice(11, 16) };
}

/** The browser's IANA time zone ("UTC" when it does not say). */
export function timeZone() {
  return Intl.DateTimeFormat().resolvedOptions().timeZone || "UTC";
}
