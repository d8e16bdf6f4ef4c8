//! The command-line conventions every binary shares. Numbers may be negative wherever a number
//! or a list of numbers is taken (`robot goal 1 -0.5 0`, `--laser -0.1,0,0`): clap by default
//! reads `-0.5` as a short flag, which made poses in the lower-left quadrant impossible to type.

use clap::{ArgMatches, Command, FromArgMatches};

/// Lets every value-taking argument of `cmd` and its subcommands (recursively) take a negative
/// number; arguments whose value name is a comma list (`X,Y,YAW`) take any value starting with
/// `-` (a list like `-0.1,0,0` is not a number to clap). A flag after such an option is read as
/// its value and then fails the option's own parsing with a message naming it.
pub fn accept_negative_numbers(cmd: Command) -> Command {
    cmd.mut_args(|arg| {
        if !arg.get_action().takes_values() {
            return arg;
        }
        let list = arg.get_value_names().is_some_and(|names| names.iter().any(|n| n.contains(',')));
        let arg = arg.allow_negative_numbers(true);
        if list {
            arg.allow_hyphen_values(true)
        } else {
            arg
        }
    })
    .mut_subcommands(accept_negative_numbers)
}

/// Parses the process's arguments into `T` with [`accept_negative_numbers`]; on bad arguments
/// prints clap's message and exits with status 2 (as `T::parse()` does).
pub fn parse<T: clap::CommandFactory + FromArgMatches>() -> T {
    parse_from(std::env::args_os())
}

/// [`parse`] from the given arguments (the first one is the program name).
pub fn parse_from<T, I, A>(args: I) -> T
where
    T: clap::CommandFactory + FromArgMatches,
    I: IntoIterator<Item = A>,
    A: Into<std::ffi::OsString> + Clone,
{
    let mut matches: ArgMatches = accept_negative_numbers(T::command()).get_matches_from(args);
    T::from_arg_matches_mut(&mut matches).unwrap_or_else(|e| e.format(&mut T::command()).exit())
}

/// [`parse_from`] returning clap's error instead of exiting (for tests).
pub fn try_parse_from<T, I, A>(args: I) -> Result<T, clap::Error>
where
    T: clap::CommandFactory + FromArgMatches,
    I: IntoIterator<Item = A>,
    A: Into<std::ffi::OsString> + Clone,
{
    let mut matches = accept_negative_numbers(T::command()).try_get_matches_from(args)?;
    T::from_arg_matches_mut(&mut matches)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use clap::{Parser, Subcommand};

    #[derive(Debug, Parser)]
    struct Top {
        #[command(subcommand)]
        command: Sub,
    }

    #[derive(Debug, Subcommand)]
    enum Sub {
        Goal {
            x: f64,
            y: f64,
            theta: f64,
        },
        Bench {
            #[arg(long, value_name = "X,Y,YAW")]
            laser: Option<String>,
            #[arg(long)]
            scale: Option<f64>,
            #[arg(long)]
            json: bool,
        },
    }

    #[test]
    fn negative_positionals_options_and_lists_parse() {
        let Sub::Goal { x, y, theta } = try_parse_from::<Top, _, _>(["t", "goal", "1", "-0.5", "-3"]).unwrap().command else { panic!() };
        assert_eq!((x, y, theta), (1.0, -0.5, -3.0));
        let Sub::Bench { laser, scale, json } = try_parse_from::<Top, _, _>(["t", "bench", "--laser", "-0.1,0,0", "--scale", "-0.002", "--json"]).unwrap().command else { panic!() };
        assert_eq!((laser.as_deref(), scale, json), (Some("-0.1,0,0"), Some(-0.002), true));
        // Plain clap (without the convention) refuses the same line: the test would catch a
        // binary that forgot it.
        assert!(Top::try_parse_from(["t", "goal", "1", "-0.5", "-3"]).is_err());
        // Unknown flags are still errors.
        assert!(try_parse_from::<Top, _, _>(["t", "bench", "--scale", "-x"]).is_err());
    }
}
